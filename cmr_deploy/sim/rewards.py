"""Rewards of the legged_gym family for PPO fine-tuning (the perceptive-teacher issue), vectorized over
n environments. Every term is one function of (n, .) arrays, its equation in its comment, its weight
in REWARD_WEIGHTS (reward per policy step = dt x sum_k w_k r_k, as legged_gym scales by dt).

Frames: velocities in the pelvis body frame except the command (heading frame, as commands are
given); heights in m above the terrain under the point; torques N m, joint velocities rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TRACKING_SIGMA = 0.25  # (m/s)^2 and (rad/s)^2: width of the exponential tracking kernels
BASE_HEIGHT_TARGET = 0.75  # m, the G1 pelvis standing at its default pose
FEET_AIR_TARGET = 0.4  # s: swing duration rewarded per touchdown
CLEARANCE_TARGET = 0.08  # m: foot height above the terrain during swing

# term -> weight (legged_gym / unitree_rl_gym magnitudes for a humanoid; positive = reward)
REWARD_WEIGHTS = {
    "tracking_lin_vel": 1.0,
    "tracking_ang_vel": 0.5,
    "lin_vel_z": -2.0,
    "ang_vel_xy": -0.05,
    "orientation": -1.0,
    "base_height": -10.0,
    "torques": -1e-5,
    "dof_vel": -1e-3,
    "action_rate": -0.01,
    "feet_air_time": 1.0,
    "feet_clearance": -1.0,
    "stumble": -1.0,
    "termination": -200.0,
}


@dataclass
class RewardInputs:
    command: np.ndarray  # (n, 3) vx, vy (m/s), yaw rate (rad/s)
    lin_vel: np.ndarray  # (n, 3) base linear velocity, body frame
    ang_vel: np.ndarray  # (n, 3) base angular velocity, body frame
    gravity: np.ndarray  # (n, 3) projected gravity, body frame
    base_height: np.ndarray  # (n,) pelvis above the terrain
    torque: np.ndarray  # (n, J)
    qdot: np.ndarray  # (n, J)
    action: np.ndarray  # (n, A)
    last_action: np.ndarray  # (n, A)
    first_contact: np.ndarray  # (n, F) bool: the foot touched down this step
    air_time: np.ndarray  # (n, F) s in the air before this step's touchdown (or so far)
    contact: np.ndarray  # (n, F) bool
    foot_height: np.ndarray  # (n, F) above the terrain
    foot_force_xy: np.ndarray  # (n, F) horizontal contact force, N
    foot_force_z: np.ndarray  # (n, F) vertical contact force, N
    fell: np.ndarray  # (n,) bool: the episode ended in a fall (not a timeout)


def terms(x: RewardInputs) -> dict[str, np.ndarray]:
    """Every term's (n,) value, unweighted."""
    moving = np.linalg.norm(x.command[:, :2], axis=1) > 0.1
    swing = ~x.contact
    return {
        # exp(-||c_xy - v_xy||^2 / sigma)
        "tracking_lin_vel": np.exp(-np.sum((x.command[:, :2] - x.lin_vel[:, :2]) ** 2, axis=1) / TRACKING_SIGMA),
        # exp(-(c_yaw - w_z)^2 / sigma)
        "tracking_ang_vel": np.exp(-((x.command[:, 2] - x.ang_vel[:, 2]) ** 2) / TRACKING_SIGMA),
        "lin_vel_z": x.lin_vel[:, 2] ** 2,  # v_z^2
        "ang_vel_xy": np.sum(x.ang_vel[:, :2] ** 2, axis=1),  # w_x^2 + w_y^2
        "orientation": np.sum(x.gravity[:, :2] ** 2, axis=1),  # g_x^2 + g_y^2 (0 upright)
        "base_height": (x.base_height - BASE_HEIGHT_TARGET) ** 2,  # (h - h_target)^2
        "torques": np.sum(x.torque**2, axis=1),  # sum_j tau_j^2
        "dof_vel": np.sum(x.qdot**2, axis=1),  # sum_j qdot_j^2
        "action_rate": np.sum((x.action - x.last_action) ** 2, axis=1),  # sum_j (a_t - a_t-1)^2
        # sum_feet (air_time - target) at touchdown, only while commanded to move
        "feet_air_time": np.sum((x.air_time - FEET_AIR_TARGET) * x.first_contact, axis=1) * moving,
        # sum_feet (h_foot - h_target)^2 during swing
        "feet_clearance": np.sum(((x.foot_height - CLEARANCE_TARGET) ** 2) * swing, axis=1),
        # 1 when a foot's horizontal force exceeds 5 x its vertical one (hitting a riser's edge)
        "stumble": np.any(x.foot_force_xy > 5.0 * np.abs(x.foot_force_z), axis=1).astype(float),
        "termination": x.fell.astype(float),  # 1 on a fall
    }


def reward(x: RewardInputs, dt: float, weights: dict[str, float] | None = None) -> tuple[np.ndarray, dict]:
    """(n,) reward of one policy step, r = dt x sum_k w_k term_k, and the weighted terms' means."""
    w = weights or REWARD_WEIGHTS
    t = terms(x)
    total = np.zeros(len(x.base_height))
    parts = {}
    for k, wk in w.items():
        v = dt * wk * t[k]
        total += v
        parts[k] = float(v.mean())
    return total, parts


class AirTime:
    """Per-foot time in the air (s) of n environments; `step(contact)` returns (first_contact, air_time
    before this step's update) as the feet_air_time term needs them."""

    def __init__(self, n: int, feet: int, dt: float):
        self.dt = dt
        self.air = np.zeros((n, feet))
        self.was = np.ones((n, feet), dtype=bool)

    def reset(self, i=slice(None)) -> None:
        self.air[i] = 0.0
        self.was[i] = True

    def step(self, contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.air += self.dt
        first = contact & ~self.was
        air = self.air.copy()
        self.air[contact] = 0.0
        self.was = contact.copy()
        return first, air
