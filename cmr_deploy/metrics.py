"""Per-step records of an episode and the metrics computed from them (each formula once, here).

Per policy step t (dt = control period): c_t the command (vx, vy, yaw rate) and m_t the measured
(vx, vy, yaw rate) in the pelvis yaw frame; tau_t and qdot_t the torque (N m) and velocity (rad/s)
of every driven joint at the end of the step; a_t the raw policy output. Differences that need
earlier steps (dof_acc, action_rate, action_smoothness) start where those steps exist.
"""

from __future__ import annotations

import numpy as np

METRICS = (
    "tracking_error",
    "tracking_error_lin",
    "tracking_error_yaw",
    "joint_power",
    "dof_vel",
    "dof_acc",
    "action_rate",
    "action_smoothness",
    "distance",
    "fall_rate",
    "episode_length",
)
UNITS = {
    "tracking_error": "mixed",
    "tracking_error_lin": "m/s",
    "tracking_error_yaw": "rad/s",
    "joint_power": "W",
    "dof_vel": "rad^2/s^2",
    "dof_acc": "rad^2/s^4",
    "action_rate": "-",
    "action_smoothness": "-",
    "distance": "m",
    "fall_rate": "-",
    "episode_length": "s",
}


class EpisodeRecord:
    """Preallocated per-step arrays for one episode."""

    def __init__(self, max_steps: int, n_joints: int, n_actions: int):
        self.command = np.zeros((max_steps, 3))
        self.measured = np.zeros((max_steps, 3))
        self.tau = np.zeros((max_steps, n_joints))
        self.qdot = np.zeros((max_steps, n_joints))
        self.action = np.zeros((max_steps, n_actions))
        self.xy = np.zeros((max_steps + 1, 2))
        self.n = 0

    def start(self, xy: np.ndarray) -> None:
        self.n = 0
        self.xy[0] = xy

    def add(self, command, measured, tau, qdot, action, xy) -> None:
        i = self.n
        self.command[i] = command
        self.measured[i] = measured
        self.tau[i] = tau
        self.qdot[i] = qdot
        self.action[i] = action
        self.xy[i + 1] = xy
        self.n = i + 1


def step_metrics(rec: EpisodeRecord, dt: float) -> dict[str, np.ndarray]:
    """Per-step series (length n) of the metrics that are means over steps."""
    n = rec.n
    err = rec.command[:n] - rec.measured[:n]
    qd, a = rec.qdot[:n], rec.action[:n]
    acc = np.zeros(n)
    rate = np.zeros(n)
    smooth = np.zeros(n)
    if n > 1:
        acc[1:] = np.sum((np.diff(qd, axis=0) / dt) ** 2, axis=1)  # sum_j ((qdot_t - qdot_{t-1}) / dt)^2
        rate[1:] = np.sum(np.diff(a, axis=0) ** 2, axis=1)  # sum_j (a_t - a_{t-1})^2
    if n > 2:
        smooth[2:] = np.sum((a[2:] - 2 * a[1:-1] + a[:-2]) ** 2, axis=1)  # sum_j (a_t - 2a_{t-1} + a_{t-2})^2
    return {
        "tracking_error": np.linalg.norm(err, axis=1),  # ||c_t - m_t|| over (vx, vy, yaw rate)
        "tracking_error_lin": np.linalg.norm(err[:, :2], axis=1),  # ||(vx, vy)_cmd - (vx, vy)_meas||
        "tracking_error_yaw": np.abs(err[:, 2]),  # |yaw_rate_cmd - yaw_rate_meas|
        "joint_power": np.sum(np.abs(rec.tau[:n] * qd), axis=1),  # sum_j |tau_j * qdot_j|
        "dof_vel": np.sum(qd**2, axis=1),  # sum_j qdot_j^2
        "dof_acc": acc,
        "action_rate": rate,
        "action_smoothness": smooth,
    }


def episode_metrics(rec: EpisodeRecord, dt: float, fell: bool) -> dict[str, float]:
    """Means over the episode's steps, plus distance, fall flag and length."""
    n = rec.n
    series = step_metrics(rec, dt)
    first = {"dof_acc": 1, "action_rate": 1, "action_smoothness": 2}
    out = {}
    for k, v in series.items():
        v = v[first.get(k, 0) :]
        out[k] = float(v.mean()) if v.size else float("nan")
    out["distance"] = float(np.linalg.norm(rec.xy[n] - rec.xy[0]))  # planar net displacement ||p_T - p_0||_xy
    out["fall_rate"] = float(fell)  # 1 for an episode that fell; its mean over episodes is the fall rate
    out["episode_length"] = n * dt  # simulated seconds until the end or the fall
    return out


def summarize(episodes: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Mean and (population) std over episodes of every metric, ignoring NaN."""
    out = {}
    for k in METRICS:
        v = np.array([e[k] for e in episodes], dtype=float)
        v = v[np.isfinite(v)]
        out[k] = {
            "mean": float(v.mean()) if v.size else float("nan"),
            "std": float(v.std()) if v.size else float("nan"),
        }
    return out
