"""Torch only, and the only wing that imports it: the networks (`nn/`: CMR, HIM, LCP, naive, losses,
checkpoints, foreign formats), DAgger distillation and PPO fine-tuning (configuration and losses in
`distill` / `finetune`, rollouts in `*_rollout`, loops in `*_runner`, the dataset in `storage`, processes
in `workers`, who steps what in `layout`) and the export to ONNX."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["TrainConfig", "train", "FinetuneConfig", "export_checkpoint"]
__getattr__ = lazy_api(
    __name__,
    {
        "TrainConfig": "distill",
        "train": "distill_runner",
        "FinetuneConfig": "finetune",
        "export_checkpoint": "export",
    },
)
