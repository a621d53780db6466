"""One reader for every `--contract FILE`: a TOML contract or a framework's deploy config, told apart by
content (never by the file name):

- TOML that parses: a contract (complete, or the keys another framework's ONNX metadata lacks);
- YAML with `joint_ids_map`, `observations` and `actions`: unitree_rl_lab's / unitree_rl_mjlab's
  params/deploy.yaml;
- YAML with `num_obs`, `num_actions`, `kps` and `default_angles`: a unitree_rl_gym G1 deploy config
  (deploy_real's when it has `leg_joint2motor_idx` or `control_dt`);
- YAML with `scene`, `observations`, `actions` and `sim`: an Isaac Lab env.yaml, refused: it does not
  hold the order of the articulation's joints (Isaac Lab resolves it when the scene loads), which the
  actions and joint observations follow; its run's params/deploy.yaml does.
"""

from __future__ import annotations

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10 (the robot's computer): the same parser as tomli
    import tomli as tomllib
from pathlib import Path
from typing import Any

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks import unitree_rl_gym, unitree_rl_lab
from cmr_deploy.core.frameworks.built import Built, FrameworkTable
from cmr_deploy.core.frameworks.yaml_file import load_yaml

TOML_CONTRACT = "TOML contract"


def _is_env_yaml(cfg: Any) -> bool:
    return isinstance(cfg, dict) and {"scene", "observations", "actions", "sim"} <= set(cfg)


def build_contract_table(path: str | Path) -> Built:
    """The contract table a file describes, with each key's provenance, told apart by content."""
    path = Path(path)
    if path.is_dir():
        raise CmrError(f"contract file {path}: is a folder, expected a TOML contract or a deploy config")
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise CmrError(f"contract file not found: {path}") from None
    except UnicodeDecodeError:
        raise CmrError(f"contract file {path}: not a text file") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as toml_error:
        table = None
        toml_msg = " ".join(str(toml_error).split())
    if table is not None:
        return Built(TOML_CONTRACT, table, {k: str(path.name) for k in table})
    try:
        cfg = load_yaml(text, f"contract file {path}") if text.strip() else None
    except CmrError:
        if "!!python/" in text:  # a framework's YAML with a tag that would build objects: say so
            raise
        raise CmrError(f"contract file {path}: not valid TOML ({toml_msg}) nor YAML") from None
    where = f"{path}"
    if unitree_rl_lab.is_deploy_yaml(cfg):
        return unitree_rl_lab.build(cfg, where)
    if unitree_rl_gym.is_rl_gym(cfg):
        return unitree_rl_gym.build(cfg, where)
    if _is_env_yaml(cfg):
        raise CmrError(
            f"{path}: an Isaac Lab env.yaml does not hold the order of the articulation's joints; give the run's "
            "params/deploy.yaml (unitree_rl_lab's export_deploy_cfg) or a TOML contract"
        )
    if isinstance(cfg, dict):
        keys = ", ".join(list(cfg)[:6])
        raise CmrError(
            f"contract file {path}: neither a TOML contract, a deploy.yaml (joint_ids_map, observations, actions) "
            f"nor a unitree_rl_gym config (num_obs, num_actions, kps, default_angles); found keys {keys}"
        )
    raise CmrError(f"contract file {path}: not valid TOML ({toml_msg}) nor a YAML table")


def read_contract_file(path: str | Path) -> dict[str, Any]:
    """The raw contract table of `--contract FILE` (not validated: it may complete an ONNX's metadata);
    a framework's deploy config gives a `FrameworkTable`, whose I/O names yield to the model's."""
    built = build_contract_table(path)
    return built.table if built.framework == TOML_CONTRACT else FrameworkTable(built.table)


def load_contract_file(path: str | Path) -> PolicyContract:
    """Read and validate the contract of `--contract FILE`."""
    table = read_contract_file(path)
    try:
        return contract_mod.from_dict(table)
    except CmrError as e:
        raise CmrError(f"{path}: {e}") from None


def contract_text(path: str | Path) -> str:
    """`cmr-contract`'s output: the file's contract, validated, as commented TOML."""
    from cmr_deploy.core.frameworks.write_toml import contract_toml

    built = build_contract_table(path)
    try:
        contract_mod.from_dict(built.table)
    except CmrError as e:
        raise CmrError(f"{path}: {e}") from None
    return contract_toml(built, Path(path).name)
