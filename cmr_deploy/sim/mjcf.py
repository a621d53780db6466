"""Load a G1 MJCF, bind the contract's joints by name, give its actuators the contract's gains.

Any G1 MJCF whose joint names match works: what a file lacks (actuators, armature, effort limits)
is added by joint name, from the contract (gains) and from the project's own G1 model (motor
armature and effort limits). World-body geoms of the file (a floor) are replaced by the terrain.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import mujoco
import numpy as np

from cmr_deploy.core.contract import PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import HOLD_KD, HOLD_KP, MOTOR_INDEX
from cmr_deploy.core.portable import portable_path
from cmr_deploy.core.robot_file import DEFAULT_ROBOT, ROBOTS_DIR, load_spec  # noqa: F401 (re-exported)

BASE_BODY = "pelvis"


@functools.cache
def _motor_constants() -> dict[str, tuple[float, np.ndarray]]:
    """Armature and effort range per joint name, from the project's own G1 model (compiled once per
    process: every environment built, and every renewed training patch, reads it; read-only)."""
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
    out = {}
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            out[m.joint(j).name] = (float(m.dof_armature[m.jnt_dofadr[j]]), m.jnt_actfrcrange[j].copy())
    return out


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z)."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, float), np.asarray(b, float))
    return out


def weld_joint(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, angle: float) -> None:
    """Remove hinge `joint`, attaching its body rigidly to the parent at joint angle `angle` (rad).

    The body turns by (angle - ref) about the joint axis through the joint anchor, both in the body
    frame: pos' = pos + R (p - R_a p), quat' = quat * q_a (R the body's rotation, R_a, q_a the turn).
    Actuators on the joint go with it."""
    body = joint.parent
    if body.alt.type != mujoco.mjtOrientation.mjORIENTATION_QUAT:
        raise CmrError(f"robot model: body '{body.name}' is oriented by euler/axisangle; lock needs a quat")
    axis = np.asarray(joint.axis, float)
    axis = axis / np.linalg.norm(axis)
    q_a = np.zeros(4)
    mujoco.mju_axisAngle2Quat(q_a, axis, float(angle) - float(joint.ref))
    r_a, r_b = np.zeros(9), np.zeros(9)
    mujoco.mju_quat2Mat(r_a, q_a)
    quat = np.asarray(body.quat, float) / np.linalg.norm(body.quat)
    mujoco.mju_quat2Mat(r_b, quat)
    p = np.asarray(joint.pos, float)
    body.pos = np.asarray(body.pos, float) + r_b.reshape(3, 3) @ (p - r_a.reshape(3, 3) @ p)
    body.quat = _quat_mul(quat, q_a)
    for a in list(spec.actuators):
        if a.trntype == mujoco.mjtTrn.mjTRN_JOINT and a.target == joint.name:
            spec.delete(a)
    spec.delete(joint)


def hold_joint(spec: mujoco.MjSpec, joint: mujoco.MjsJoint, angle: float, kp: float, kd: float) -> mujoco.MjsActuator:
    """Keep hinge `joint` and hold it at `angle` (rad) by a PD actuator that needs no ctrl, as the robot
    holds a motor no policy drives: tau = kp (angle - q) - kd qdot (bias terms kp angle, -kp, -kd)."""
    a = spec.add_actuator()
    a.name = f"cmr_hold_{joint.name}"
    a.trntype = mujoco.mjtTrn.mjTRN_JOINT
    a.target = joint.name
    a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    a.gainprm[0] = 0.0
    a.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    a.biasprm[:3] = (kp * angle, -kp, -kd)
    a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return a


def _hinge(joints: dict[str, mujoco.MjsJoint], name: str, source: str, kind: str, why: str) -> mujoco.MjsJoint:
    """The hinge joint `name` of the file; a one-line CmrError if it is missing or not a hinge."""
    j = joints.get(name)
    if j is None:
        raise CmrError(f"robot file {source}: no joint '{name}' ({why})")
    if j.type != mujoco.mjtJoint.mjJNT_HINGE:
        raise CmrError(f"robot file {source}: {kind} '{name}' is not a hinge joint")
    return j


def _limit_effort(a: mujoco.MjsActuator, j: mujoco.MjsJoint, constants: dict) -> None:
    """Clamp actuator `a` to joint `j`'s own effort range, else to the project's G1 motor's (by name)."""
    own = j.actfrclimited == mujoco.mjtLimited.mjLIMITED_TRUE
    frc = j.actfrcrange if own else constants.get(j.name, (0.0, None))[1]
    if frc is not None:
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = frc


def _lock(spec: mujoco.MjSpec, contract: PolicyContract, source: str, hold_scale: float) -> list[str]:
    """Weld the contract's locked joints (hold_scale 0), or hold them by PD at core.g1's hold gains x
    hold_scale, with the G1's effort limits and armature where the file has none."""
    joints = {j.name: j for j in spec.joints}
    # a G1 motor the file does not have (a variant's model: g1_23dof.xml) is locked already
    gone = [n for n in contract.locked_joints if n not in joints and n in MOTOR_INDEX]
    locked = {n: a for n, a in contract.locked_joints.items() if n not in gone}
    notes = [f"{portable_path(source)}: {len(gone)} locked joints not in the file (this G1 has none there): "
             f"{', '.join(gone)}"] if gone else []
    for name in locked:
        _hinge(joints, name, source, "locked joint", "a locked_joints entry of the policy contract")
        if hold_scale > 0 and name not in MOTOR_INDEX:
            raise CmrError(f"--perturb locked_hold_scale: locked joint '{name}' is no G1 motor (no hold gains)")
    if not locked:
        return notes
    if hold_scale == 0:
        for name, angle in locked.items():
            weld_joint(spec, joints[name], angle)
        return notes + [f"{portable_path(source)}: {len(locked)} joints locked (welded at the contract's angles)"]
    constants = _motor_constants()
    for a in list(spec.actuators):  # the file's own actuators on them would act beside the hold
        if a.trntype == mujoco.mjtTrn.mjTRN_JOINT and a.target in locked:
            spec.delete(a)
    for name, angle in locked.items():
        j, m = joints[name], MOTOR_INDEX[name]
        if j.armature == 0.0 and name in constants:
            j.armature = constants[name][0]
        _limit_effort(hold_joint(spec, j, angle, hold_scale * HOLD_KP[m], hold_scale * HOLD_KD[m]), j, constants)
    return notes + [f"{portable_path(source)}: {len(locked)} locked joints held by PD at the robot's hold "
                    f"gains x {hold_scale:g} (not welded)"]


def prepare_spec(spec: mujoco.MjSpec, contract: PolicyContract, source: str, hold_scale: float = 0.0) -> list[str]:
    """Edit `spec` in place: weld the contract's locked joints (or hold them by PD: `hold_scale` > 0,
    the perturbation axis locked_hold_scale), give every driven joint armature and a joint actuator.
    Every hinge of the robot must be driven or locked.

    Returns notes for the user (what was added). Raises CmrError if a contract joint is missing.
    """
    notes: list[str] = []
    joints = {j.name: j for j in spec.joints}
    for name in contract.joint_names:
        _hinge(joints, name, source, "joint", "named by the policy contract")
    if BASE_BODY not in {b.name for b in spec.bodies}:
        raise CmrError(f"robot file {source}: no body '{BASE_BODY}' (the floating base)")
    notes += _lock(spec, contract, source, hold_scale)
    driven = set(contract.joint_names) | set(contract.locked_joints)
    loose = [j.name for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_HINGE and j.name not in driven]
    if loose:
        more = f" and {len(loose) - 3} more" if len(loose) > 3 else ""
        raise CmrError(
            f"robot file {source}: {len(loose)} joints are neither driven nor locked by the contract "
            f"({', '.join(loose[:3])}{more}); add them to joint_names or locked_joints"
        )
    joints = {j.name: j for j in spec.joints}
    spec.option.timestep = contract.sim_dt
    if spec.option.integrator == mujoco.mjtIntegrator.mjINT_EULER:
        notes.append(f"{portable_path(source)}: integrator Euler (MuJoCo's default where a file sets none): the "
                     "servos' damping is explicit and can go unstable at high kd (the project's G1 and mjlab's runs "
                     "use implicitfast; <option integrator=\"implicitfast\"/> in the file sets it)")
    # World geoms (floors) give way to the terrain.
    for g in list(spec.worldbody.geoms):
        spec.delete(g)
    constants = None
    actuated = {a.target for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT}
    missing_arm, added = [], []
    for name in contract.joint_names:
        j = joints[name]
        if j.armature == 0.0 or name not in actuated:
            constants = constants or _motor_constants()
        if j.armature == 0.0 and name in constants:
            j.armature = constants[name][0]
            missing_arm.append(name)
        if name not in actuated:
            a = spec.add_actuator()
            a.name = f"cmr_{name}"
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            a.target = name
            _limit_effort(a, j, constants)
            added.append(name)
    if missing_arm:
        notes.append(
            f"{portable_path(source)}: no armature on {len(missing_arm)} joints; using the project's G1 motor values"
        )
    if added:
        notes.append(
            f"{portable_path(source)}: added position actuators for {len(added)} joints (gains from the contract)"
        )
    return notes


@dataclass
class Robot:
    """A compiled model with the contract's joints bound by name to qpos/qvel/actuator indices."""

    model: mujoco.MjModel
    data: mujoco.MjData
    qpos_idx: np.ndarray  # per contract.joint_names
    dof_idx: np.ndarray
    act_idx: np.ndarray
    action_sel: np.ndarray  # positions of contract.action_joints within joint_names
    obs_sel: np.ndarray  # positions of contract.obs_joints within joint_names
    base_body: int
    notes: list[str]
    default: np.ndarray  # default pose per joint_names (rad)
    action_offset: np.ndarray  # rad, per action joint: target = offset + scale * clip(action)
    action_scale: np.ndarray  # per action joint
    action_clip: float  # inf when the contract has none
    # locked joints held by PD (locked_hold_scale > 0; empty when welded): their actuators, qpos and
    # dof addresses and angles (rad), contract.locked_joints order
    hold_act: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    hold_qpos: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    hold_dof: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    hold_angle: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def rest_ctrl(self) -> np.ndarray:
        """ctrl (per joint_names) that holds the default pose: for action joints the action whose
        target is their default (0 when the offset is the default), the default itself for held joints."""
        c = self.default.copy()
        c[self.action_sel] = (self.default[self.action_sel] - self.action_offset) / self.action_scale
        return c

    def targets(self, ctrl: np.ndarray) -> np.ndarray:
        """PD targets (rad, per joint_names) the actuators form from their ctrl (per joint_names):
        offset + scale * clip(action) for action joints, ctrl itself for held joints."""
        t = np.array(ctrl, dtype=float)
        a = np.clip(t[self.action_sel], -self.action_clip, self.action_clip)
        t[self.action_sel] = self.action_offset + self.action_scale * a
        return t

    @classmethod
    def bind(cls, model: mujoco.MjModel, contract: PolicyContract, notes: list[str] | None = None) -> Robot:
        """Resolve every contract joint by name and set actuator gains to the contract's kp/kd."""
        act_by_joint = {
            int(model.actuator_trnid[a, 0]): a
            for a in range(model.nu)
            if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        }
        qpos_idx, dof_idx, act = _joint_addresses(model, contract, act_by_joint)
        index = {n: i for i, n in enumerate(contract.joint_names)}
        action_sel = np.asarray([index[n] for n in contract.action_joints])
        default, offset, scale = _position_servos(model, contract, act, action_sel)
        base = _free_base(model)
        held = [(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n), a) for n, a in contract.locked_joints.items()]
        held = [(j, a) for j, a in held if j >= 0]  # welded joints are gone from the model
        hj = np.asarray([j for j, _ in held], int)
        return cls(
            model=model,
            data=mujoco.MjData(model),
            qpos_idx=qpos_idx,
            dof_idx=dof_idx,
            act_idx=act,
            action_sel=action_sel,
            obs_sel=np.asarray([index[n] for n in contract.obs_joints]),
            base_body=base,
            notes=list(notes or []),
            default=default,
            action_offset=np.array(offset),
            action_scale=np.array(scale),
            action_clip=np.inf if contract.action_clip is None else float(contract.action_clip),
            hold_act=np.asarray([act_by_joint[j] for j in hj], int),
            hold_qpos=model.jnt_qposadr[hj],
            hold_dof=model.jnt_dofadr[hj],
            hold_angle=np.asarray([a for _, a in held], float),
        )

    @property
    def base_qpos(self) -> int:
        return int(self.model.jnt_qposadr[self.model.body_jntadr[self.base_body]])

    @property
    def base_dof(self) -> int:
        return int(self.model.jnt_dofadr[self.model.body_jntadr[self.base_body]])

    def lowest_point(self, data: mujoco.MjData | None = None) -> float:
        """World z of the lowest point of any colliding geom (boxes, spheres, capsules, ellipsoids),
        in `data` (default: the robot's own)."""
        m, d = self.model, data if data is not None else self.data
        low = np.inf
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == 0 or (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0):
                continue
            size, pos, rot = m.geom_size[g], d.geom_xpos[g], d.geom_xmat[g].reshape(3, 3)
            t = m.geom_type[g]
            if t == mujoco.mjtGeom.mjGEOM_BOX:
                corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * size
                z = (pos + corners @ rot.T)[:, 2].min()
            elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
                z = pos[2] - size[0]
            elif t in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
                ends = pos + np.outer([-1, 1], rot[:, 2] * size[1])
                z = ends[:, 2].min() - size[0]
            else:
                z = pos[2] - m.geom_rbound[g]
            low = min(low, z)
        return float(low)


def _joint_addresses(model: mujoco.MjModel, contract: PolicyContract, act_by_joint: dict[int, int]) -> tuple:
    """(qpos addresses, dof addresses, actuators) of the contract's joints, by name, in its order."""
    qpos_idx, dof_idx, act_idx = [], [], []
    for name in contract.joint_names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise CmrError(f"robot model: no joint '{name}' (named by the policy contract)")
        if jid not in act_by_joint:
            raise CmrError(f"robot model: joint '{name}' has no actuator")
        qpos_idx.append(model.jnt_qposadr[jid])
        dof_idx.append(model.jnt_dofadr[jid])
        act_idx.append(act_by_joint[jid])
    return np.asarray(qpos_idx), np.asarray(dof_idx), np.asarray(act_idx)


def _position_servos(model: mujoco.MjModel, contract: PolicyContract, act: np.ndarray, action_sel: np.ndarray) -> tuple:
    """The contract's joints' actuators made its position servos; (default pose, action offset, scale)."""
    # Position servo on every contract joint: tau = kp * (target - q) - kd * qdot, clamped to the
    # actuator's force range. Held joints take the target itself as ctrl. Action joints take the
    # policy's action as ctrl and the actuator forms the target: with gain kp * scale and bias
    # kp * offset, tau = kp * (offset + scale * clip(a) - q) - kd * qdot, the clip being the
    # actuator's ctrlrange (offset: the contract's action_offset, else the default pose). So a
    # policy step is one copy of the action into ctrl.
    kp, kd = np.asarray(contract.kp), np.asarray(contract.kd)
    scale = np.broadcast_to(np.asarray(contract.action_scale, float), (len(action_sel),))
    default = np.asarray(contract.default_pos, float)
    offset = default[action_sel] if contract.action_offset is None else np.asarray(contract.action_offset, float)
    gain, bias0 = kp.astype(float), np.zeros(len(act))
    gain[action_sel] = kp[action_sel] * scale
    bias0[action_sel] = kp[action_sel] * offset
    model.actuator_gaintype[act] = mujoco.mjtGain.mjGAIN_FIXED
    model.actuator_biastype[act] = mujoco.mjtBias.mjBIAS_AFFINE
    model.actuator_dyntype[act] = mujoco.mjtDyn.mjDYN_NONE
    model.actuator_gear[act] = 0.0
    model.actuator_gear[act, 0] = 1.0
    model.actuator_gainprm[act] = 0.0
    model.actuator_gainprm[act, 0] = gain
    model.actuator_biasprm[act] = 0.0
    model.actuator_biasprm[act, 0] = bias0
    model.actuator_biasprm[act, 1] = -kp
    model.actuator_biasprm[act, 2] = -kd
    model.actuator_ctrllimited[act] = 0
    if contract.action_clip is not None:
        a_act = act[action_sel]
        model.actuator_ctrllimited[a_act] = 1
        model.actuator_ctrlrange[a_act] = (-float(contract.action_clip), float(contract.action_clip))
    return default, offset, scale


def _free_base(model: mujoco.MjModel) -> int:
    """The base body's id; one line unless it has a free joint."""
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
    if (
        base < 0
        or model.body_jntnum[base] < 1
        or model.jnt_type[model.body_jntadr[base]] != mujoco.mjtJoint.mjJNT_FREE
    ):
        raise CmrError(f"robot model: body '{BASE_BODY}' must have a free joint")
    return base
