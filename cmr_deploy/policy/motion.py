"""A motion-tracking policy's clip (`contract.Motion`): the model gives the reference at each frame through
its time input, and the policy observes it (`motion_command`: the reference joints; `motion_ref_ori_b`: the
reference anchor's orientation seen from the robot's). Frames: world z up; rotations as 3x3 matrices,
body to world; yaw about world z. The same playback (`Playback`: the hold at frame 0, the one-tick lag, the
re-heading) and the same anchor orientation (`anchor_rotation`: from the pelvis IMU and the waist joints,
as the robot has it) serve the simulator and the robot."""

from __future__ import annotations

import math

import numpy as np

from cmr_deploy.core import rotation
from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError


def rot6(R: np.ndarray) -> np.ndarray:
    """[R00, R01, R10, R11, R20, R21]: the first two columns row by row (holosoma's, BeyondMimic's and
    unitree_rl_lab's 6-D orientation)."""
    return np.asarray(R)[..., :, :2].reshape(*np.shape(R)[:-2], 6)


def yaw_of(R: np.ndarray) -> float:
    """rad: the heading of a rotation's x axis about world z (`core.rotation.yaw_of`, for one)."""
    return float(rotation.yaw_of(np.asarray(R)[None])[0])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quat_matrix(q: np.ndarray, order: str) -> np.ndarray:
    """The rotation of a quaternion given as w x y z ("wxyz") or x y z w ("xyzw"), normalised first."""
    w = np.array([q[0], q[1], q[2], q[3]] if order == "wxyz" else [q[3], q[0], q[1], q[2]], float)
    return rotation.quats_to_mats((w / (np.linalg.norm(w) or 1.0))[None])[0]


def ref_ori_b(R_robot: np.ndarray, R_ref: np.ndarray, yaw_offset: float) -> np.ndarray:
    """motion_ref_ori_b: rot6(R_robot^T Rz(yaw_offset) R_ref), the reference anchor re-headed so that the
    clip's start heading is the robot's at the start (yaw_offset = yaw_robot0 - yaw_ref0), seen from the
    robot's anchor."""
    return rot6(R_robot.T @ rot_z(yaw_offset) @ R_ref)


def placed(p_ref: np.ndarray, p_ref0: np.ndarray, p_robot0: np.ndarray, head: np.ndarray) -> np.ndarray:
    """Reference positions (..., 3, m, the clip's world) in the robot's world: their path since the clip's
    start re-headed by `head` (Rz(yaw_offset)) and started where the robot's anchor started
    (motion_tracking_controller's alignment: x, y and z)."""
    return p_robot0 + (np.asarray(p_ref) - p_ref0) @ head.T  # p_robot0 + head (p_ref - p_ref0)


def ref_pos_b(R_robot: np.ndarray, p_robot: np.ndarray, p_placed: np.ndarray) -> np.ndarray:
    """motion_anchor_pos_b (m, the robot anchor's frame): R_robot^T (p_placed - p_robot), the reference
    anchor `placed` in the robot's world, seen from the robot's anchor."""
    return R_robot.T @ (p_placed - p_robot)


WAIST = ("waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint")  # pelvis -> torso_link, axes z, x, y


def anchor_rotation(anchor: str, R_pelvis: np.ndarray, waist: np.ndarray | None = None) -> np.ndarray:
    """The anchor body's rotation (body -> world) as the robot has it: the pelvis IMU's for the pelvis;
    for torso_link, R_pelvis Rz(yaw) Rx(roll) Ry(pitch) of the waist joints' q (rad, in WAIST's order), the
    G1's chain (its joint origins carry no rotation; holosoma and unitree_rl_lab compute it so)."""
    if anchor == "pelvis":
        return np.asarray(R_pelvis, float)
    if anchor != "torso_link":
        raise CmrError(f"motion anchor body '{anchor}': expected pelvis or torso_link (the bodies the robot's IMU "
                       "and waist joints give)")
    y, r, p = (float(v) for v in waist)
    cr, sr, cp, sp = math.cos(r), math.sin(r), math.cos(p), math.sin(p)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return np.asarray(R_pelvis, float) @ rot_z(y) @ Rx @ Ry


class Clip:
    """The clip of a motion policy's model: `step(obs, frame)` runs the model at `frame` and returns its
    action and reference (joint_pos, joint_vel: action-joint order; anchor_pos m; anchor_rot 3x3, the
    clip's world frame). `frames`: the clip's length, where the model's reference stops changing."""

    def __init__(self, session, contract: PolicyContract, where: str):
        if contract.motion is None:
            raise CmrError(f"{where}: not a motion-tracking policy (its contract has no [motion] table)")
        self.session, self.c, self.m = session, contract, contract.motion
        self._obs = np.zeros((1, contract.obs_dim), np.float32)
        self._t = np.zeros((1, 1), np.float32)
        m = self.m
        self._names = [contract.action_output, m.joint_pos_output, m.joint_vel_output, m.anchor_pos_output,
                       m.anchor_quat_output]
        self.frames = self._length()

    def step(self, obs: np.ndarray, frame: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """The action and the reference at `frame`; with the model's bodies (`bodies_pos`, (B, 3)) where
        it gives them."""
        self._obs[0] = obs
        self._t[0, 0] = frame
        a, jp, jv, pos, quat = self.session.run(self._names, {self.c.obs_input: self._obs, self.m.time_input: self._t})
        i = self.m.anchor_index
        bodies = {"bodies_pos": pos[0].astype(float)} if i >= 0 else {}  # every tracked body's, m (world)
        pos, quat = (pos[0], quat[0]) if i < 0 else (pos[0, i], quat[0, i])  # the anchor's row of every body
        return a[0], {"joint_pos": jp[0].astype(float), "joint_vel": jv[0].astype(float), **bodies,
                      "anchor_pos": pos.astype(float), "anchor_rot": quat_matrix(quat, self.m.quat_order)}

    def _length(self) -> int:
        """The first frame from which the reference no longer changes (the model clamps its clock), + 1;
        found by bisection, as the reference of a clip's last frame repeats beyond it."""
        def ref(k: int) -> np.ndarray:
            _, r = self.step(self._obs[0], k)
            return np.concatenate([r["joint_pos"], r["anchor_pos"]])

        end = ref(2**24)
        lo, hi = 0, 2**24  # ref(hi) == end; find the least such frame
        if np.array_equal(ref(0), end):
            raise CmrError("motion policy: its reference does not change with its time input: no clip to play")
        while hi - lo > 1:
            mid = (lo + hi) // 2
            lo, hi = (lo, mid) if np.array_equal(ref(mid), end) else (mid, hi)
        return hi + 1


class Playback:
    """One playing of a clip, the same in the simulator and on the robot: `hold` policy steps with the
    clip's clock pinned at frame 0 (the policy brings the robot to the clip's first pose), then one frame
    per step for `frames` frames. Each step observes the reference the previous call returned (holosoma's
    one-tick lag); the reference anchor is re-headed onto the robot's heading at the first step (yaw only,
    as motion_tracking_controller does)."""

    def __init__(self, clip: Clip, frames: int, hold: int):
        self.clip, self.frames, self.hold = clip, frames, hold
        _, self.ref0 = clip.step(np.zeros(clip.c.obs_dim, np.float32), 0)
        self.reset()

    def reset(self) -> None:
        """Back to the clip's start, before its first step (the re-heading fixed again then); no model call."""
        self.k, self.yaw_offset, self.head, self.p0, self.ref = 0, None, None, None, self.ref0

    @property
    def frame(self) -> int:
        """The clip's frame the next `act` asks the model for (its last once the clip has played)."""
        return min(max(0, self.k - self.hold), self.frames - 1)

    @property
    def done(self) -> bool:
        return self.k >= self.hold + self.frames

    def terms(self, R_anchor: np.ndarray, p_anchor: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The motion terms (batch of one) for a robot whose anchor is at R_anchor (and p_anchor, m, world:
        where the robot knows it, for motion_anchor_pos_b); the first call fixes the re-heading (yaw_offset =
        yaw_robot0 - yaw_ref0) and the start (p0: the robot's anchor then)."""
        if self.yaw_offset is None:
            self.yaw_offset = yaw_of(R_anchor) - yaw_of(self.ref0["anchor_rot"])
            self.head = rot_z(self.yaw_offset)  # the re-heading, as a rotation (the metrics' and recordings')
            self.p0 = None if p_anchor is None else np.array(p_anchor, float)
        r = self.ref
        out = {"motion_command": np.concatenate([r["joint_pos"], r["joint_vel"]])[None, :],
               "motion_ref_ori_b": ref_ori_b(R_anchor, r["anchor_rot"], self.yaw_offset)[None, :]}
        if p_anchor is not None:
            p = placed(r["anchor_pos"], self.ref0["anchor_pos"], self.p0, self.head)
            out["motion_anchor_pos_b"] = ref_pos_b(R_anchor, p_anchor, p)[None, :]
        return out

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The model at this step's frame: its action; the reference it returns is the next step's."""
        a, self.ref = self.clip.step(obs, self.frame)
        self.k += 1
        return a
