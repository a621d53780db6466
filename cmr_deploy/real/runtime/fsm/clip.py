"""A motion clip on the robot (`policy.motion`: the same playback as cmr-sim2sim's; the model's clip or a mimic
policy's motion CSV, `policy.motion_file`): its first frame's pose,
where ramp and hold bring the robot; in the policy state the clip's first frame held for --clip-hold s, then
a frame per control period for the clip (or --duration's seconds of it); the motion terms from the LowState
(the anchor from the pelvis IMU's quaternion and the waist joints' q); the clip's frame of each step."""

from __future__ import annotations

import numpy as np

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.policy.motion import WAIST, Playback, anchor_rotation, quat_matrix
from cmr_deploy.policy.motion_file import clip_for
from cmr_deploy.real.runtime.state import motor_indices


class ClipSource:
    """The clip of one motion policy (`session`: its ONNX session) played from its first frame."""

    def __init__(self, session, c: PolicyContract, where: str, seconds: float, hold_s: float, motion=None,
                 motion_fps: float | None = None):
        self.clip = clip_for(session, c, where, motion, motion_fps)
        self.anchor = c.motion.anchor_body
        anchor_rotation(self.anchor, np.eye(3), np.zeros(3))  # one line now for an anchor the robot cannot compute
        self.waist = motor_indices(list(WAIST), "the waist") if self.anchor == "torso_link" else None
        frames = self.clip.frames if not seconds else min(self.clip.frames, max(1, round(seconds / c.control_dt)))
        self.frames, self.hold = frames, round(hold_s / c.control_dt)
        self.action_motors = motor_indices(c.action_joints, "contract action_joints")
        self.play = Playback(self.clip, self.frames, self.hold)
        if not np.isfinite(self.play.ref0["joint_pos"]).all():
            raise CmrError(f"{where}: the clip's first frame is not finite")

    def first_pose(self, q: np.ndarray) -> np.ndarray:
        """`q` (motor order) with the action motors at the clip's first frame: the pose ramp and hold reach."""
        out = q.copy()
        out[self.action_motors] = self.play.ref0["joint_pos"]
        return out

    def restart(self) -> None:
        self.play.reset()  # no model call: this runs inside the loop's tick

    @property
    def frame(self) -> int:
        """The clip's frame of the next step (its last one once the clip has played)."""
        return self.play.frame

    @property
    def done(self) -> bool:
        return self.play.done

    def terms(self, rec: np.ndarray) -> dict[str, np.ndarray]:
        """The motion terms of LowState `rec` (IMU quaternion w, x, y, z: pelvis to world)."""
        R = quat_matrix(rec["imu_state"]["quaternion"], "wxyz")
        q = rec["motor_state"]["q"]
        return self.play.terms(anchor_rotation(self.anchor, R, None if self.waist is None else q[self.waist]))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The model at this step's frame (the last, tracked while clip_end holds it, once the clip has played)."""
        return self.play.act(obs)
