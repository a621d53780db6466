"""Tiny ONNX policies built with onnx.helper, so tests need no trained model."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from cmr_deploy.core.contract import METADATA_KEY, PolicyContract


def linear_policy(
    path: Path,
    contract: PolicyContract | None,
    weight: np.ndarray | None = None,
    latent_dim: int = 0,
    obs_dim: int | None = None,
    act_dim: int | None = None,
    latent_weight: np.ndarray | None = None,
    batch: int | str = "batch",
    pin_batch: bool = False,
    output: str = "action",
) -> Path:
    """action = obs @ weight (zeros by default); optional latent = tanh(obs @ W2); contract in metadata.
    `batch`: the first dimension of inputs and outputs (1: fixed, as a batch-1 export declares it);
    `pin_batch`: the action passes a Reshape to (1, A), a graph that hard-codes its batch of one;
    `output`: the action output's name (Isaac Lab's exporter calls it actions)."""
    obs_dim = obs_dim or contract.obs_dim
    act_dim = act_dim or len(contract.action_joints)
    w = np.zeros((obs_dim, act_dim), np.float32) if weight is None else weight.astype(np.float32)
    inits = [numpy_helper.from_array(w, "W")]
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["a0" if pin_batch else output])]
    if pin_batch:
        inits.append(numpy_helper.from_array(np.array([1, act_dim], np.int64), "pinned"))
        nodes.append(helper.make_node("Reshape", ["a0", "pinned"], [output]))
    outputs = [helper.make_tensor_value_info(output, TensorProto.FLOAT, [batch, act_dim])]
    if latent_weight is not None:  # a linear latent: latent = obs @ latent_weight
        latent_dim = latent_weight.shape[1]
        inits.append(numpy_helper.from_array(latent_weight.astype(np.float32), "W2"))
        nodes.append(helper.make_node("MatMul", ["obs", "W2"], ["latent"]))
    elif latent_dim:
        w2 = np.random.default_rng(0).normal(0, 0.1, (obs_dim, latent_dim)).astype(np.float32)
        inits.append(numpy_helper.from_array(w2, "W2"))
        nodes += [helper.make_node("MatMul", ["obs", "W2"], ["z"]), helper.make_node("Tanh", ["z"], ["latent"])]
    if latent_dim:
        outputs.append(helper.make_tensor_value_info("latent", TensorProto.FLOAT, [batch, latent_dim]))
    graph = helper.make_graph(
        nodes,
        "linear_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [batch, obs_dim])],
        outputs,
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if contract is not None:
        if latent_dim:
            contract = dataclasses.replace(contract, latent_output="latent")
        helper.set_model_props(model, {METADATA_KEY: contract.to_json()})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def nan_on_command_policy(path: Path, contract: PolicyContract, vx_above: float) -> Path:
    """action = 0 until the commanded vx in the observation exceeds `vx_above`, NaN from then on
    (0 * log(vx_above - vx)): a policy that goes non-finite mid-run, on the cue of a command script."""
    a, _ = contract.term_slices()["command_lin_vel"]
    scale = float(np.atleast_1d(next(t.scale for t in contract.terms if t.name == "command_lin_vel"))[0])
    obs_dim, act_dim = contract.obs_dim, len(contract.action_joints)
    inits = [
        numpy_helper.from_array(np.zeros((obs_dim, act_dim), np.float32), "W"),
        numpy_helper.from_array(np.array([a], np.int64), "start"),
        numpy_helper.from_array(np.array([a + 1], np.int64), "end"),
        numpy_helper.from_array(np.array([1], np.int64), "axis"),
        numpy_helper.from_array(np.array(vx_above * scale, np.float32), "edge"),
        numpy_helper.from_array(np.array(0.0, np.float32), "zero"),
    ]
    nodes = [
        helper.make_node("MatMul", ["obs", "W"], ["a0"]),
        helper.make_node("Slice", ["obs", "start", "end", "axis"], ["vx"]),
        helper.make_node("Sub", ["edge", "vx"], ["room"]),
        helper.make_node("Log", ["room"], ["lg"]),  # NaN once room < 0 (-inf at 0: 0 * -inf is NaN)
        helper.make_node("Mul", ["lg", "zero"], ["poison"]),
        helper.make_node("Add", ["a0", "poison"], ["action"]),
    ]
    graph = helper.make_graph(nodes, "nan_on_command", [helper.make_tensor_value_info("obs", TensorProto.FLOAT,
                              ["batch", obs_dim])], [helper.make_tensor_value_info("action", TensorProto.FLOAT,
                              ["batch", act_dim])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    helper.set_model_props(model, {METADATA_KEY: contract.to_json()})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


# Isaac Lab's articulation order for the G1 29-DOF (unitree_rl_lab's joint_ids_map; BeyondMimic's metadata)
ISAAC_ORDER = [f"{s}_{j}_joint" for trio in (("hip_pitch", "waist_yaw"), ("hip_roll", "waist_roll"),
                                              ("hip_yaw", "waist_pitch")) for s, j in
               (("left", trio[0]), ("right", trio[0]), ("waist", trio[1][6:]))]
ISAAC_ORDER += [f"{s}_{j}_joint" for pair in (("knee", "shoulder_pitch"), ("ankle_pitch", "shoulder_roll"),
                                              ("ankle_roll", "shoulder_yaw")) for j in pair for s in ("left", "right")]
ISAAC_ORDER += [f"{s}_{j}_joint" for j in ("elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
                for s in ("left", "right")]
TRACKED = ["pelvis", "left_hip_roll_link", "left_knee_link", "left_ankle_roll_link", "right_hip_roll_link",
           "right_knee_link", "right_ankle_roll_link", "torso_link", "left_shoulder_roll_link", "left_elbow_link",
           "left_wrist_yaw_link", "right_shoulder_roll_link", "right_elbow_link", "right_wrist_yaw_link"]
BM_TERMS_160 = ["command", "motion_anchor_pos_b", "motion_anchor_ori_b", "base_lin_vel", "base_ang_vel",
                "joint_pos", "joint_vel", "actions"]
BM_TERMS_154 = [t for t in BM_TERMS_160 if t not in ("motion_anchor_pos_b", "base_lin_vel")]


def _csv3(values) -> str:
    """whole_body_tracking's list_to_csv_str: numbers with 3 decimals, strings as they are, comma-separated."""
    return ",".join(f"{v:.3f}" if isinstance(v, int | float) else str(v) for v in values)


def beyondmimic_policy(path: Path, frames: int = 150, state_estimation: bool = False, tracks: bool = True,
                       obs_width: int | None = None, drop: tuple[str, ...] = (), rise: float = 0.0) -> Path:
    """A policy in whole_body_tracking's exported format (utils/exporter.py): inputs obs [1, 160 or 154]
    and time_step [1, 1]; outputs actions, joint_pos, joint_vel [1, 29] and body_pos_w, body_quat_w (w x y z),
    body_lin_vel_w, body_ang_vel_w [1, 14, *] at min(time_step, frames - 1); metadata as 3-decimal CSV
    strings in Isaac Lab's joint order. The clip: the G1 standing, its arms swinging (0.4 rad at 0.5 Hz),
    its bodies from MuJoCo's kinematics of the project's G1. `tracks`: the action is the clip's joint target,
    (command - default) / scale, read from the observation's first term (else zero); `obs_width` declares
    another input width than the terms'; `drop` removes metadata keys; `rise` m: every body of the clip rises
    by this much over the clip (a reference no robot standing on the ground follows)."""
    import mujoco

    from cmr_deploy.core.g1 import G1_MOTORS
    from cmr_deploy.core.robot_file import DEFAULT_ROBOT
    from cmr_deploy.core.robot_limits import joint_limits

    names, n = ISAAC_ORDER, len(ISAAC_ORDER)
    effort = dict(zip(G1_MOTORS, joint_limits().effort, strict=True))
    pose = {"hip_pitch": -0.312, "knee": 0.669, "ankle_pitch": -0.363, "shoulder_pitch": 0.2, "elbow": 0.6}
    default = np.array([next((v for k, v in pose.items() if f"_{k}_" in j), 0.0) for j in names])  # BeyondMimic's
    kp = np.array([350.0 if "hip" in j or "knee" in j or "waist" in j else 300.0 if "ankle" in j else 40.0
                   for j in names])
    kd = np.where(kp > 50, 10.0, 2.0)
    scale = np.array([round(0.25 * effort[j] / k, 3) for j, k in zip(names, kp, strict=True)])
    t = np.arange(frames) * 0.02
    q = np.repeat(default[None], frames, 0)
    for j, sign in (("left_shoulder_roll_joint", 1.0), ("right_shoulder_roll_joint", -1.0)):
        q[:, names.index(j)] += sign * 0.4 * (1 - np.cos(2 * np.pi * 0.5 * t)) / 2
    dq = np.gradient(q, 0.02, axis=0)
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_ROBOT))
    d = mujoco.MjData(m)
    ids = [m.body(b).id for b in TRACKED]
    pos, quat = np.zeros((frames, len(TRACKED), 3)), np.zeros((frames, len(TRACKED), 4))
    for k in range(frames):
        d.qpos[:7] = [0.0, 0.0, 0.793, 1.0, 0.0, 0.0, 0.0]
        for i, j in enumerate(names):
            d.qpos[m.jnt_qposadr[m.joint(j).id]] = q[k, i]
        mujoco.mj_kinematics(m, d)
        pos[k], quat[k] = d.xpos[ids], d.xquat[ids]
        pos[k, :, 2] += rise * k / max(frames - 1, 1)
    terms = BM_TERMS_160 if state_estimation else BM_TERMS_154
    width = obs_width or (58 + 6 + 3 + 29 + 29 + 29 + (6 if state_estimation else 0))
    w = np.zeros((width, n), np.float32)
    bias = np.zeros(n, np.float32)
    if tracks:  # the command's first 29 values are the clip's joint positions: a = (q_ref - default) / scale
        w[np.arange(n), np.arange(n)] = 1.0 / scale
        bias[:] = -default / scale
    f32 = np.float32
    inits = [numpy_helper.from_array(w, "W"), numpy_helper.from_array(bias, "b"),
             numpy_helper.from_array(np.array(frames - 1, np.int64), "last"),
             numpy_helper.from_array(np.array([-1], np.int64), "minus_one")]
    tables = {"joint_pos": q, "joint_vel": dq, "body_pos_w": pos, "body_quat_w": quat,
              "body_lin_vel_w": np.zeros_like(pos), "body_ang_vel_w": np.zeros_like(pos)}
    inits += [numpy_helper.from_array(v.astype(f32), f"T_{k}") for k, v in tables.items()]
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["a0"]), helper.make_node("Add", ["a0", "b"], ["actions"]),
             helper.make_node("Cast", ["time_step"], ["ts"], to=TensorProto.INT64),
             helper.make_node("Squeeze", ["ts", "minus_one"], ["ts1"]),  # time_step.long().squeeze(-1)
             helper.make_node("Min", ["ts1", "last"], ["idx"])]
    nodes += [helper.make_node("Gather", [f"T_{k}", "idx"], [k], axis=0) for k in tables]
    outs = [helper.make_tensor_value_info("actions", TensorProto.FLOAT, [1, n])]
    outs += [helper.make_tensor_value_info(k, TensorProto.FLOAT, [1, *v.shape[1:]]) for k, v in tables.items()]
    ins = [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, width]),
           helper.make_tensor_value_info("time_step", TensorProto.FLOAT, [1, 1])]
    graph = helper.make_graph(nodes, "beyondmimic", ins, outs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    meta = {"run_path": "lab/tracking/run", "joint_names": _csv3(names), "joint_stiffness": _csv3(kp.tolist()),
            "joint_damping": _csv3(kd.tolist()), "default_joint_pos": _csv3(default.tolist()),
            "command_names": "motion", "observation_names": _csv3(terms),
            "observation_history_lengths": _csv3([1] * len(terms)), "action_scale": _csv3(scale.tolist()),
            "anchor_body_name": "torso_link", "body_names": _csv3(TRACKED)}
    helper.set_model_props(model, {k: v for k, v in meta.items() if k not in drop})
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def mimic_policy(folder: Path, seconds: float = 3.0, fps: float = 60.0) -> tuple[Path, Path, Path]:
    """A unitree_rl_lab mimic policy as its exporter and deploy keep one (State_Mimic): a plain ONNX (obs
    [1, 154] -> actions, the BeyondMimic Wo-State-Estimation terms), its params/deploy.yaml (the 29-DOF form of
    the 23-DOF dance_102's: motion_command and motion_anchor_ori_b with command_name motion, commands {}),
    and a motion CSV at `fps` (root x y z, quaternion x y z w, the joints in SDK order): the G1 standing, its
    shoulders rolling out 0.4 rad at 0.5 Hz. The action is the clip's joint target, read from the
    observation's motion_command. (onnx, deploy.yaml, csv)."""
    import yaml

    from cmr_deploy.core.g1 import G1_MOTORS

    folder.mkdir(parents=True, exist_ok=True)
    names, n = ISAAC_ORDER, len(ISAAC_ORDER)
    ids = [G1_MOTORS.index(j) for j in names]
    pose = {"hip_pitch": -0.312, "knee": 0.669, "ankle_pitch": -0.363, "shoulder_pitch": 0.2, "elbow": 0.6}
    default = np.array([next((v for k, v in pose.items() if f"_{k}_" in j), 0.0) for j in names])
    kp = np.array([350.0 if "hip" in j or "knee" in j or "waist" in j else 300.0 if "ankle" in j else 40.0
                   for j in names])
    kd = np.where(kp > 50, 10.0, 2.0)
    scale = np.where(kp > 50, 0.25, 0.5)
    w = np.zeros((154, n), np.float32)
    w[np.arange(n), np.arange(n)] = 1.0 / scale
    inits = [numpy_helper.from_array(w, "W"), numpy_helper.from_array((-default / scale).astype(np.float32), "b")]
    nodes = [helper.make_node("MatMul", ["obs", "W"], ["a0"]), helper.make_node("Add", ["a0", "b"], ["actions"])]
    graph = helper.make_graph(nodes, "mimic", [helper.make_tensor_value_info("obs", TensorProto.FLOAT, [1, 154])],
                              [helper.make_tensor_value_info("actions", TensorProto.FLOAT, [1, n])], inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(folder / "policy.onnx"))
    sdk = lambda v: [float(v[ids.index(m)]) for m in range(n)]  # noqa: E731 - policy order -> SDK order
    ones = lambda k: [1.0] * k  # noqa: E731
    term = lambda k, params=None: {"params": params or {}, "clip": None, "scale": ones(k), "history_length": 1}  # noqa: E731
    cfg = {"joint_ids_map": ids, "step_dt": 0.02, "stiffness": sdk(kp), "damping": sdk(kd),
           "default_joint_pos": default.tolist(), "commands": {},
           "actions": {"JointPositionAction": {"clip": None, "joint_names": [".*"], "scale": scale.tolist(),
                                               "offset": default.tolist(), "joint_ids": None}},
           "observations": {"motion_command": term(2 * n, {"command_name": "motion"}),
                            "motion_anchor_ori_b": term(6, {"command_name": "motion"}), "base_ang_vel": term(3),
                            "joint_pos_rel": term(n), "joint_vel_rel": term(n), "last_action": term(n)}}
    (folder / "deploy.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))  # the terms in their order
    t = np.arange(int(seconds * fps) + 1) / fps
    q = np.repeat(np.array(sdk(default))[None], t.size, 0)
    for j, sign in (("left_shoulder_roll_joint", 1.0), ("right_shoulder_roll_joint", -1.0)):
        q[:, G1_MOTORS.index(j)] += sign * 0.4 * (1 - np.cos(2 * np.pi * 0.5 * t)) / 2
    root = np.tile([0.0, 0.0, 0.793, 0.0, 0.0, 0.0, 1.0], (t.size, 1))
    np.savetxt(folder / "motion.csv", np.hstack([root, q]), delimiter=",", fmt="%.6f")
    return folder / "policy.onnx", folder / "deploy.yaml", folder / "motion.csv"
