"""The G1's joint ranges and effort limits by motor: what the robot's runtime needs of the robot model.

For the project's G1 they come from a table beside its MJCF (`g1_29dof.limits.json`, written from the
model compiled by MuJoCo: `python tools/maintain/write_limits.py`; a test compares the two), so the
runtime installs and runs where MuJoCo does not (Python 3.10 on the robot's computer); another robot
file is compiled by MuJoCo. Units: rad, N m (inf: no effort limit in the file).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.core.robot_file import DEFAULT_ROBOT

TABLE = DEFAULT_ROBOT.with_suffix(".limits.json")


@dataclass(frozen=True)
class JointLimits:
    """Per G1 motor, in motor order: the joint's range (rad) and its effort limit (N m, inf: none)."""

    lo: np.ndarray
    hi: np.ndarray
    effort: np.ndarray

    @classmethod
    def from_model(cls, model) -> JointLimits:
        """From a compiled MuJoCo model, joints bound by name (every G1 motor a limited hinge)."""
        import mujoco

        n = len(G1_MOTORS)
        lo, hi, effort = np.zeros(n), np.zeros(n), np.full(n, np.inf)
        for i, name in enumerate(G1_MOTORS):
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if j < 0 or not model.jnt_limited[j]:
                raise CmrError(f"robot model: joint '{name}' is missing or has no range: no safe target clip")
            lo[i], hi[i] = model.jnt_range[j]
            e = float(np.abs(model.jnt_actfrcrange[j]).max())
            effort[i] = e if e > 0 else np.inf
        return cls(lo, hi, effort)

    def to_json(self) -> str:
        return json.dumps({m: {"range": [float(a), float(b)], "effort": None if not np.isfinite(e) else float(e)}
                           for m, a, b, e in zip(G1_MOTORS, self.lo, self.hi, self.effort, strict=True)},
                          indent=1) + "\n"

    @classmethod
    def from_json(cls, text: str, where: str) -> JointLimits:
        try:
            raw = json.loads(text)
            rows = [raw[m] for m in G1_MOTORS]
            lo, hi = np.array([r["range"] for r in rows], float).T
            effort = np.array([np.inf if r["effort"] is None else r["effort"] for r in rows], float)
        except (KeyError, TypeError, ValueError) as e:
            raise CmrError(f"{where}: not a joint-limits table of the G1's motors ({type(e).__name__}: {e})") from None
        return cls(lo, hi, effort)


def joint_limits(robot: str | Path | None = None) -> JointLimits:
    """The project's G1 (robot None): its table; another robot file: compiled by MuJoCo."""
    if robot is None or Path(robot).resolve() == DEFAULT_ROBOT.resolve():
        return JointLimits.from_json(TABLE.read_text(), str(TABLE.name))
    from cmr_deploy.core.robot_file import compile_robot

    return JointLimits.from_model(compile_robot(robot))
