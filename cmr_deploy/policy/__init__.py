"""What a policy is told and how it is called, the same in the simulator and on the robot: the
observation builder (terms, scales, clips, history, gait clock), velocity commands (ranges, schedules,
heading hold) and the ONNX policy (onnxruntime, its contract from metadata or a sidecar)."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["OnnxPolicy", "ObservationBuilder", "GaitClock", "CommandRanges"]
__getattr__ = lazy_api(
    __name__,
    {
        "OnnxPolicy": "onnx",
        "ObservationBuilder": "observation",
        "GaitClock": "observation",
        "CommandRanges": "commands",
    },
)
