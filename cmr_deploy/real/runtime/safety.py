"""The safety layer every outgoing LowCmd passes, whatever produced it (the policy, the ramp, a bug):
position targets clipped to each joint's range less a margin, a slew limit per elapsed second (a frame
that follows a stall may move no faster than one on time), kp and kd within bounds, non-finite values
replaced by damping.

Units: rad, rad/s, N m/rad, N m s/rad; `dt` s since the previous frame was sent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.core.robot_limits import JointLimits

DAMPING_KD = 8.0  # N m s/rad on every motor, kp 0: unitree_rl_gym's damping frame


@dataclass
class Limits:
    """Per motor (motor order, the G1's 29): joint range less `margin`, the largest target change rate,
    and the gain bounds."""

    q_lo: np.ndarray
    q_hi: np.ndarray
    slew: float  # rad/s
    kp_max: np.ndarray
    kd_max: np.ndarray
    off: np.ndarray | None = None  # motors the robot lacks or locks (core.g1_variants): kp = kd = 0 always

    @classmethod
    def from_joints(cls, joints: JointLimits, margin: float, slew: float, kp_max: np.ndarray,
                    kd_max: np.ndarray) -> Limits:
        """The joints' ranges less the margin, the slew rate, the gain bounds."""
        return cls(joints.lo + margin, joints.hi - margin, slew, np.asarray(kp_max, float), np.asarray(kd_max, float))

    @classmethod
    def from_model(cls, model, margin: float, slew: float, kp_max: np.ndarray, kd_max: np.ndarray) -> Limits:
        """As from_joints, the ranges from a compiled MuJoCo model's joints, bound by name."""
        return cls.from_joints(JointLimits.from_model(model), margin, slew, kp_max, kd_max)

    def max_step(self, dt: float) -> float:
        """rad a target may move in dt s."""
        return self.slew * dt


def damping(n: int = len(G1_MOTORS)) -> dict[str, np.ndarray]:
    """A damping frame: every motor enabled with kp 0, kd DAMPING_KD, no feed-forward torque."""
    return {"q": np.zeros(n), "dq": np.zeros(n), "kp": np.zeros(n), "kd": np.full(n, DAMPING_KD), "tau": np.zeros(n)}


def limit(frame: dict[str, np.ndarray], last_q: np.ndarray | None, lim: Limits,
          dt: float) -> tuple[dict[str, np.ndarray], bool]:
    """The frame made safe: (frame, damped). Any non-finite value -> a damping frame (damped True);
    else targets clipped to the ranges, then to last_q +- slew dt (last_q: the previous frame sent, dt s
    ago), gains to
    [0, max] (a motor with kp 0 only damps: its kd up to DAMPING_KD whatever the bound, so that a
    damping frame leaves with the damping it states), no feed-forward torque and no velocity target."""
    if not all(np.isfinite(v).all() for v in frame.values()):
        return _off(damping(len(lim.q_lo)), lim), True
    q = np.clip(frame["q"], lim.q_lo, lim.q_hi)
    if last_q is not None:
        step = lim.max_step(dt)
        q = np.clip(q, last_q - step, last_q + step)
    kp = np.clip(frame["kp"], 0.0, lim.kp_max)
    kd_max = np.where(kp == 0.0, np.maximum(lim.kd_max, DAMPING_KD), lim.kd_max)
    out = {"q": q, "dq": np.zeros_like(q), "kp": kp, "kd": np.clip(frame["kd"], 0.0, kd_max), "tau": np.zeros_like(q)}
    return _off(out, lim), False


def _off(frame: dict[str, np.ndarray], lim: Limits) -> dict[str, np.ndarray]:
    """kp = kd = 0 on the motors the robot lacks or locks, whatever the frame (damping included)."""
    if lim.off is not None and lim.off.any():
        frame["kp"] = np.where(lim.off, 0.0, frame["kp"])
        frame["kd"] = np.where(lim.off, 0.0, frame["kd"])
    return frame
