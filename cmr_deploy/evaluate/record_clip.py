"""A clip's episode in a Rerun recording (evaluate.record.RerunRecorder.clip_episode): the robot, and the
reference it tracks as a translucent second robot beside it (REFERENCE_BESIDE m to its left at the start
heading), each step's joint error and joint power.

The reference robot: the clip's joints at the frame the policy was shown, its anchor re-headed and started
where the robot's anchor started (as the metrics align it), the pelvis placed under that anchor by the
robot file's own kinematics (the anchor's pose in the pelvis frame at those joints)."""

from __future__ import annotations

import mujoco
import numpy as np

from cmr_deploy.policy.motion import placed

REFERENCE_BESIDE = 1.0  # m: the reference robot's offset to the left of the clip's aligned path
BESIDE = np.array([0.0, REFERENCE_BESIDE, 0.0])  # the same as an offset in the clip's frame (its y)


class ClipTrace:
    """Body poses (x y z, w x y z) of the robot and of its reference, per policy step of one episode."""

    def __init__(self, env, anchor: int):
        c = env.contract
        self.env, self.anchor = env, anchor
        self.ghost = mujoco.MjData(env.model)
        m = env.model
        self._q = [m.jnt_qposadr[m.joint(j).id] for j in c.action_joints]
        self._root = env.qadr  # the free joint's qpos address (position, then w x y z)
        self.robot: list[np.ndarray] = []
        self.reference: list[np.ndarray] = []
        self.joint_error: list[float] = []
        self.joint_power: list[float] = []

    def step(self, ref: dict, head: np.ndarray, p_rob0: np.ndarray, p_ref0: np.ndarray) -> None:
        """This step's poses: the robot's, and the reference `ref` re-headed by `head` from the start."""
        env, d, g = self.env, self.env.data, self.ghost
        self.robot.append(np.concatenate([d.xpos, d.xquat], axis=1).copy())
        g.qpos[:] = 0.0
        g.qpos[self._root + 3] = 1.0
        g.qpos[self._q] = ref["joint_pos"]
        mujoco.mj_kinematics(env.model, g)  # the anchor's pose in the pelvis frame at the clip's joints
        R_pa, p_pa = g.xmat[self.anchor].reshape(3, 3).copy(), g.xpos[self.anchor] - g.qpos[self._root:self._root + 3]
        R_a = head @ ref["anchor_rot"]
        p_a = placed(ref["anchor_pos"] + BESIDE, p_ref0, p_rob0, head)
        R_p = R_a @ R_pa.T  # the pelvis under the anchor: R_anchor = R_pelvis R_pa
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, R_p.ravel())
        g.qpos[self._root:self._root + 3] = p_a - R_p @ p_pa
        g.qpos[self._root + 3:self._root + 7] = quat
        mujoco.mj_kinematics(env.model, g)
        self.reference.append(np.concatenate([g.xpos, g.xquat], axis=1).copy())
        q = env.qpos[0, env._qpos]
        self.joint_error.append(float(np.abs(q - ref["joint_pos"]).mean()))
        self.joint_power.append(float(np.abs(env.joint_torque[0] * env.joint_vel[0]).sum()))

    def send(self, recorder, index: int, label: str) -> None:
        if not self.robot:
            return
        recorder.clip_episode(index, self.env, label, {"": np.stack(self.robot), "reference": np.stack(self.reference)},
                              {"tracking_error": np.array(self.joint_error), "joint_power": np.array(self.joint_power)})
