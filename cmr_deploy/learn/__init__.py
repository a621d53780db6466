"""The training wing, the only one that imports torch: the networks (`nn/`: CMR, HIM, LCP, naive, losses,
checkpoints, foreign formats), DAgger distillation and PPO fine-tuning (both configurations in
`config`, which imports no torch, so cmr-train reads its options without it; losses in `distill` /
`finetune`, rollouts in `*_rollout`, loops in `*_runner`, the dataset in `storage`, processes
in `workers`, who steps what in `layout`) and the export to ONNX."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["TrainConfig", "train", "FinetuneConfig", "export_checkpoint"]
__getattr__ = lazy_api(
    __name__,
    {
        "TrainConfig": "config",
        "train": "distill_runner",
        "FinetuneConfig": "config",
        "export_checkpoint": "export",
    },
)
