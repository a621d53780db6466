"""Per-step records of an episode and the metrics computed from them (each formula once, here).

Per policy step t (dt = control period): c_t the command (vx, vy, yaw rate) and m_t the measured
(vx, vy, yaw rate) in the pelvis yaw frame; tau_t and qdot_t the torque (N m) and velocity (rad/s)
of every driven joint at the end of the step; a_t the raw policy output. Differences that need
earlier steps (dof_acc, action_rate, action_smoothness) start where those steps exist.
"""

from __future__ import annotations

import numpy as np

from cmr_deploy.sim.sensors import heading_velocity, quats_to_mats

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
    "progress",
    "success",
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
    "progress": "m",
    "success": "-",
    "fall_rate": "-",
    "episode_length": "s",
}


def record_columns(n_joints: int, n_actions: int) -> tuple[dict[str, slice], int]:
    """Column slices of one record row (command, base qpos and qvel, torque, joint velocity, action) and its width."""
    widths = {"command": 3, "base_qpos": 7, "base_qvel": 6, "tau": n_joints, "qdot": n_joints, "action": n_actions}
    cols, start = {}, 0
    for k, w in widths.items():
        cols[k] = slice(start, start + w)
        start += w
    return cols, start


def _column(name: str, doc: str) -> property:
    return property(lambda self: self.buf[: self.n, self.cols[name]], doc=doc)


class EpisodeRecord:
    """One preallocated row per policy step: command, base pose and velocity, joint torque and
    velocity, action. Derived quantities (heading-frame velocity, distance) are computed from it
    vectorized at the end, so the per-step cost is one copy.
    """

    def __init__(self, max_steps: int, n_joints: int, n_actions: int, buf: np.ndarray | None = None):
        """`buf`: (max_steps, width) rows to record into (a RecordBatch's), else its own."""
        self.cols, width = record_columns(n_joints, n_actions)
        self.buf = np.zeros((max_steps, width)) if buf is None else buf
        self.start_qpos = np.zeros(7)
        self.direction = 0.0
        self.n = 0

    def start(self, base_qpos: np.ndarray, direction: float = 0.0) -> None:
        """Begin an episode at this base pose (free-joint qpos: position, quaternion w x y z), with
        `direction` (rad, world yaw) the traverse direction along which progress is measured."""
        self.n = 0
        self.start_qpos[:] = base_qpos
        self.direction = direction

    def add(self, command, base_qpos, base_qvel, tau, qdot, action) -> None:
        """Record one step: base_qvel is the free joint's (world linear, body angular) velocity."""
        np.concatenate((command, base_qpos, base_qvel, tau, qdot, action), out=self.buf[self.n])
        self.n += 1

    command = _column("command", "(n, 3) commanded vx, vy (m/s, heading frame), yaw rate (rad/s)")
    base_qpos = _column("base_qpos", "(n, 7) base position (m, world) and quaternion (w, x, y, z)")
    base_qvel = _column("base_qvel", "(n, 6) base linear velocity (world) and angular velocity (body)")
    tau = _column("tau", "(n, J) joint torque, N m")
    qdot = _column("qdot", "(n, J) joint velocity, rad/s")
    action = _column("action", "(n, A) raw policy output")

    @property
    def measured(self) -> np.ndarray:
        """(n, 3) measured (vx, vy, yaw rate) in the heading frame."""
        q, v = self.base_qpos, self.base_qvel
        return heading_velocity(quats_to_mats(q[:, 3:7]), v[:, :3], v[:, 3:6])


class RecordBatch:
    """EpisodeRecords of n instances in one (n, max_steps, width) buffer: a step of every instance is
    one vectorized write; `episode(i)` is instance i's record (a view)."""

    def __init__(self, n: int, max_steps: int, n_joints: int, n_actions: int):
        self.cols, width = record_columns(n_joints, n_actions)
        self.buf = np.zeros((n, max_steps, width))
        self.row = np.zeros((n, width))
        self.records = [EpisodeRecord(max_steps, n_joints, n_actions, self.buf[i]) for i in range(n)]
        self.t = np.zeros(n, dtype=np.int64)
        self._all = np.arange(n)

    def start(self, i: int, base_qpos: np.ndarray, direction: float = 0.0) -> None:
        self.records[i].start(base_qpos, direction)
        self.t[i] = 0

    def add(self, rows: np.ndarray | None, command, base_qpos, base_qvel, tau, qdot, action) -> None:
        """Record one step of the instances where the (n,) mask `rows` is set (all when None);
        arguments are (n, .) arrays."""
        row = self.row
        np.concatenate((command, base_qpos, base_qvel, tau, qdot, action), axis=1, out=row)
        if rows is None:
            self.buf[self._all, self.t] = row
            self.t += 1
            return
        idx = np.flatnonzero(rows)
        t = self.t[idx]
        self.buf[idx, t] = row[idx]
        self.t[idx] = t + 1

    def episode(self, i: int) -> EpisodeRecord:
        """Instance i's record, its length the steps recorded since its start."""
        r = self.records[i]
        r.n = int(self.t[i])
        return r


def step_metrics(rec: EpisodeRecord, dt: float) -> dict[str, np.ndarray]:
    """Per-step series (length n) of the metrics that are means over steps."""
    n = rec.n
    err = rec.command - rec.measured
    qd, a = rec.qdot, rec.action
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
        "joint_power": np.sum(np.abs(rec.tau * qd), axis=1),  # sum_j |tau_j * qdot_j|
        "dof_vel": np.sum(qd**2, axis=1),  # sum_j qdot_j^2
        "dof_acc": acc,
        "action_rate": rate,
        "action_smoothness": smooth,
    }


def progress_along(rec: EpisodeRecord) -> np.ndarray:
    """(n,) displacement of the pelvis along the traverse direction u since the start (m):
    progress_t = (p_t - p_0)_xy . u, u = (cos direction, sin direction)."""
    u = np.array([np.cos(rec.direction), np.sin(rec.direction)])
    return (rec.base_qpos[:, :2] - rec.start_qpos[:2]) @ u


def episode_metrics(rec: EpisodeRecord, dt: float, fell: bool, goal: float = np.inf) -> dict[str, float]:
    """Means over the episode's steps, plus distance, progress, success, fall flag and length.

    `goal` (m): the progress that counts as having crossed the terrain's hard section."""
    n = rec.n
    series = step_metrics(rec, dt)
    first = {"dof_acc": 1, "action_rate": 1, "action_smoothness": 2}
    out = {}
    for k, v in series.items():
        v = v[first.get(k, 0) :]
        out[k] = float(v.mean()) if v.size else float("nan")
    end = rec.base_qpos[-1, :2] if n else rec.start_qpos[:2]
    out["distance"] = float(np.linalg.norm(end - rec.start_qpos[:2]))  # planar net displacement ||p_T - p_0||_xy
    prog = progress_along(rec)
    out["progress"] = float(prog[-1]) if n else 0.0  # progress at the end or the fall
    out["success"] = float(n > 0 and prog.max() >= goal)  # 1 when the goal was reached before the episode ended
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
