"""Acceptance against a policy no one here wrote: the Holosoma G1 teacher on the project's model."""

from __future__ import annotations

from cmr_deploy.evaluate.episodes import evaluate
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig


def test_teacher_walks_on_project_model(teacher_onnx, teacher_contract):
    """8 episodes x 20 s of random commands, no noise: no falls, mean linear tracking error <= 0.35 m/s."""
    res = evaluate(OnnxPolicy(teacher_onnx, teacher_contract), RunConfig(episodes=8, duration=20.0, seed=0))
    s = res["summary"]
    assert s["fall_rate"]["mean"] == 0.0, res["episodes"]
    assert s["episode_length"]["mean"] == 20.0
    assert s["tracking_error_lin"]["mean"] <= 0.35, s["tracking_error_lin"]
    assert s["distance"]["mean"] > 1.0  # it really walks


def test_teacher_on_reference_model(teacher_onnx, teacher_contract, reference_g1):
    """--robot with the reference MJCF (no actuators, no floor): the runtime adds them by joint name."""
    res = evaluate(
        OnnxPolicy(teacher_onnx, teacher_contract),
        RunConfig(episodes=2, duration=10.0, seed=0),
        EnvConfig(robot=reference_g1),
    )
    assert any("added position actuators for 29 joints" in n for n in res["notes"])
    assert res["summary"]["fall_rate"]["mean"] == 0.0
    assert res["summary"]["tracking_error_lin"]["mean"] <= 0.4
