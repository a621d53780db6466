"""Contracts from what the training frameworks already write next to a policy, so no gain, default
or joint order is copied by hand: unitree_rl_lab's / unitree_rl_mjlab's `params/deploy.yaml`,
unitree_rl_gym's G1 deploy configs, and (in `core.framework_meta`) Holosoma's and mjlab's ONNX
metadata. `source.read_contract_file` tells a file's kind from its content."""
