"""A clip read from a motion file, for a policy whose model holds no clip (unitree_rl_lab's mimic: its
deploy's State_Mimic reads a CSV). Two formats:
- the CSV as unitree_rl_lab's and BeyondMimic's tools write it: one row per frame, no header,
  comma-separated: the root (pelvis) position (m, world), its quaternion x, y, z, w, then the G1's 29 joint
  angles in the SDK's motor order (rad); its rate is not in the file (`fps`, given);
- BeyondMimic's npz (scripts/csv_to_npz.py): `fps`, `joint_pos` and `joint_vel` (frames x joints, the
  articulation's joint order, which its policies' joint order is), `body_pos_w`, `body_quat_w` (w x y z;
  frames x bodies, the articulation's bodies, its root first: the root is row 0; the file names none).
  With `joint_names` and `body_names` (holosoma's whole-body-tracking npz, as its retargeting's
  convert_data_format_mj.py writes it and its MotionLoader reads it: `joint_pos` and `joint_vel` MuJoCo's
  qpos and qvel, the free joint's 7 and 6 columns first, which are dropped; `body_names` every MuJoCo
  body, `world` first), the joints are bound by name, the root is the `pelvis` body's rows and the anchor
  body's own rows give the reference anchor.

The reference at control period dt is the CSV's at t = k dt, linearly interpolated between its rows (the
quaternion normalised after), as State_Mimic samples it; joint velocities are forward differences (the
last repeated), as State_Mimic computes them. The anchor's orientation is the robot's rule applied to the
clip (`motion.anchor_rotation` of the root's and the clip's waist joints); its position is the root's (the
metrics use its displacement from the start, which the waist's few centimetres barely change)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, MOTOR_INDEX
from cmr_deploy.core.rotation import quats_to_mats
from cmr_deploy.policy.motion import WAIST, Clip, anchor_rotation

COLUMNS = 7 + len(G1_MOTORS)  # root position 3, root quaternion 4 (x y z w), the motors' angles


NPZ_KEYS = ("fps", "joint_pos", "joint_vel", "body_pos_w", "body_quat_w")


def read_npz(path: Path, c: PolicyContract, fps: float | None) -> tuple[float, np.ndarray, np.ndarray, tuple | None]:
    """(fps, (N, COLUMNS) rows as the CSV's, (N, joints) velocities in the policy's order, the anchor body's
    (positions, w x y z quaternions) where the file names its bodies, else None) of a BeyondMimic npz; one
    line for a file that is not one, or whose joints do not fit the policy."""
    try:
        with np.load(path) as z:
            got = {k: np.asarray(z[k], float) for k in NPZ_KEYS if k in z.files}
            names = {k: [str(x) for x in z[k]] for k in ("joint_names", "body_names") if k in z.files}
    except (OSError, ValueError) as e:
        raise CmrError(f"--motion {path}: not an npz ({type(e).__name__})") from None
    missing = [k for k in NPZ_KEYS if k not in got]
    if missing:
        raise CmrError(f"--motion {path}: an npz without '{missing[0]}' (BeyondMimic's has {', '.join(NPZ_KEYS)})")
    rate = float(got["fps"].ravel()[0])
    if fps is not None and abs(fps - rate) > 1e-9:
        raise CmrError(f"--motion-fps {fps:g}: the npz says its rate is {rate:g}")
    q, dq, n = got["joint_pos"], got["joint_vel"], len(c.action_joints)
    if "joint_names" in names:  # bound by name
        nj = len(names["joint_names"])
        if q.ndim == dq.ndim == 2 and (q.shape[1], dq.shape[1]) == (nj + 7, nj + 6):  # holosoma's qpos and qvel
            q, dq = q[:, 7:], dq[:, 6:]  # the free joint's position, w x y z quaternion and velocities dropped
        missing = [j for j in c.action_joints if j not in names["joint_names"]]
        if missing or q.ndim != 2 or q.shape[1] != nj:
            why = f"no joint '{missing[0]}'" if missing else f"joint_pos {list(q.shape)} for {nj} joint_names"
            raise CmrError(f"--motion {path}: {why} (its joint_names)")
        order = [names["joint_names"].index(j) for j in c.action_joints]
        q, dq = q[:, order], dq[:, order]
    if q.ndim != 2 or q.shape[1] != n or dq.shape != q.shape:
        raise CmrError(f"--motion {path}: joint_pos {list(q.shape)}, expected [frames, {n}] (the policy's joints)")
    pos, quat = got["body_pos_w"], got["body_quat_w"]
    if pos.shape[:1] != q.shape[:1] or pos.ndim != 3 or quat.shape[:2] != pos.shape[:2] or quat.shape[2] != 4:
        raise CmrError(f"--motion {path}: body_pos_w {list(pos.shape)} and body_quat_w {list(quat.shape)} do "
                       f"not hold {q.shape[0]} frames of bodies (x y z; w x y z)")
    bodies = names.get("body_names")
    if bodies is not None and len(bodies) != pos.shape[1]:
        raise CmrError(f"--motion {path}: {len(bodies)} body_names for {pos.shape[1]} bodies")
    root = bodies.index("pelvis") if bodies and "pelvis" in bodies else 0
    rows = np.zeros((q.shape[0], COLUMNS))
    rows[:, :3], rows[:, 3:6], rows[:, 6] = pos[:, root], quat[:, root, 1:], quat[:, root, 0]  # -> x y z w
    rows[:, 7:][:, [MOTOR_INDEX[j] for j in c.action_joints]] = q
    a = bodies.index(c.motion.anchor_body) if bodies and c.motion.anchor_body in bodies else None
    anchor = None if a is None else (pos[:, a], quat[:, a])
    return rate, _checked(rows, path), dq, anchor


def _checked(rows: np.ndarray, path) -> np.ndarray:
    if rows.shape[0] < 2 or not np.isfinite(rows).all():
        raise CmrError(f"--motion {path}: {rows.shape[0]} rows{' with non-finite values' if rows.shape[0] >= 2 else ''}"
                       ": expected at least 2 frames of finite numbers")
    return rows


def read_csv(path: Path, fps: float | None) -> np.ndarray:
    """(N, COLUMNS) the file's rows; one line for a file that is not one."""
    if fps is None or not np.isfinite(fps) or fps <= 0:
        raise CmrError(f"--motion {path}: give its rate, --motion-fps FPS (a motion CSV has none: unitree_rl_lab's "
                       "config.yaml says 60, BeyondMimic's CSVs are 30)")
    try:
        rows = np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError) as e:
        raise CmrError(f"--motion {path}: not a motion CSV of numbers ({type(e).__name__})") from None
    if rows.shape[1] != COLUMNS:
        raise CmrError(f"--motion {path}: {rows.shape[1]} columns, expected {COLUMNS} (root x y z, quaternion "
                       f"x y z w, the {len(G1_MOTORS)} joints in the SDK's order)")
    return _checked(rows, path)


class FileClip:
    """The clip of a plain policy (obs -> action) from a motion CSV, with `Clip`'s interface: `frames` at
    the contract's control period, `step(obs, frame)` -> (action, reference)."""

    def __init__(self, session, c: PolicyContract, path: Path, fps: float | None):
        vel_given = anchor = None
        if Path(path).suffix.lower() == ".npz":
            fps, rows, vel_given, anchor = read_npz(Path(path), c, fps)
        else:
            rows = read_csv(Path(path), fps)
        dt, n = c.control_dt, rows.shape[0]
        self.session, self.c, self.m = session, c, c.motion
        self.frames = int(np.floor((n - 1) / fps / dt + 1e-9)) + 1
        u = np.minimum(np.arange(self.frames) * dt * fps, n - 1)  # each frame's row, fractional
        i = np.minimum(u.astype(int), n - 2)
        a = (u - i)[:, None]

        def at(x: np.ndarray) -> np.ndarray:  # the rows of `x` at each frame: linear between rows, as State_Mimic
            return x[i] * (1 - a) + x[i + 1] * a

        def unit(q: np.ndarray) -> np.ndarray:  # interpolated quaternions back on the unit sphere
            return q / np.linalg.norm(q, axis=1, keepdims=True)

        motors = [MOTOR_INDEX[j] for j in c.action_joints]
        q = at(rows[:, 7:])
        self._q = q[:, motors]
        if vel_given is not None:  # the npz's own velocities (Isaac Sim's replay)
            self._dq = at(vel_given)
        else:  # forward differences of the file's joints, the last repeated
            vel = np.diff(rows[:, 7:], axis=0, append=rows[-1:, 7:]) * fps
            vel[-1] = vel[-2]
            self._dq = at(vel)[:, motors]
        if anchor is not None:  # the file's own anchor body
            p_a, q_a = (at(x) for x in anchor)
            self._pos, self._rot = p_a, quats_to_mats(unit(q_a))
        else:  # the anchor from the root and the waist (anchor_rotation)
            root = quats_to_mats(unit(at(rows[:, 3:7]))[:, [3, 0, 1, 2]])  # x y z w -> w x y z
            waist = q[:, [MOTOR_INDEX[j] for j in WAIST]]
            self._rot = np.stack([anchor_rotation(self.m.anchor_body, r, w) for r, w in zip(root, waist)])
            self._pos = at(rows[:, :3])
        self._names = [c.action_output]
        self._obs = np.zeros((1, c.obs_dim), np.float32)

    def step(self, obs: np.ndarray, frame: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The policy's action on `obs`, and the clip's reference at `frame` (its last beyond the clip)."""
        self._obs[0] = obs
        (a,) = self.session.run(self._names, {self.c.obs_input: self._obs})
        k = min(max(int(frame), 0), self.frames - 1)
        return a[0], {"joint_pos": self._q[k], "joint_vel": self._dq[k], "anchor_pos": self._pos[k],
                      "anchor_rot": self._rot[k]}


def clip_for(session, c: PolicyContract, where: str, motion: Path | None = None, fps: float | None = None):
    """A motion policy's clip: the model's (`Clip`) or its motion file's (`FileClip`); one line when the
    file is missing, or given for a model that holds its own clip."""
    if c.motion is None:
        raise CmrError(f"{where}: not a motion-tracking policy (its contract has no [motion] table)")
    if c.motion.source == "file":
        if motion is None:
            raise CmrError(f"{where}: a mimic policy reads its clip from a motion file: give --motion FILE.csv "
                           "(and --motion-fps)")
        return FileClip(session, c, motion, fps)
    if motion is not None:
        raise CmrError(f"--motion {motion}: {where} holds its own clip (its time input); give no motion file")
    return Clip(session, c, where)
