"""Does holosoma's PPO dancing policy complete its clip in cmr-deploy's MuJoCo G1 (issue #60's question
before any product code)? It is run as holosoma_inference's sim-to-sim flow runs it (README.md §1): the
robot stands at the default pose, the policy starts with its clock pinned at frame 0 for HOLD_S (the
policy walks the robot to the clip's first frame), then the clock advances one frame per 20 ms tick.

The 154-wide observation, term by term in holosoma's alphabetical order: the previous raw action (clipped
to +-100), the pelvis gyro, q - default, dq, the previous ONNX call's reference joint_pos and joint_vel
(the one-tick lag of wbt.py), and rot6(R_torso^T Rz(yaw_robot0 - yaw_ref0) R_ref_torso): the torso
frames read from MuJoCo's kinematics (equal, for this robot, to the IMU and waist closed form). Targets
are default + scale * clip(a, -100, 100), scale = 0.25 effort / kp per joint (the training config's
action_scales_by_effort_limit_over_p_gain), kp and kd from the ONNX, physics 200 Hz, decimation 4.

    python experiments/motion_tracking/play_holosoma.py ../shared/motion/ppo_g1_29dof_dancing.onnx \
        --episodes 8 --seed 601 [--frames N] [--out J]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import mujoco
import numpy as np
import onnxruntime as ort

from cmr_deploy.core.contract import PolicyContract, Term
from cmr_deploy.sim.env import EnvConfig, G1Env
from cmr_deploy.sim.terrain import make_terrain

HOLD_S = 2.0  # s at frame 0 before the clip's clock starts (holosoma: START, then START_MOTION_CLIP)
CLIP = 100.0  # holosoma's action clip


def spec(path: str) -> dict:
    """What the ONNX's metadata says: joints, gains, the default pose, the per-joint action scale."""
    m = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    meta = m.get_modelmeta().custom_metadata_map
    ec = json.loads(meta["experiment_config"])
    joints = json.loads(meta["dof_names"])
    kp, kd = np.array(json.loads(meta["kp"])), np.array(json.loads(meta["kd"]))
    robot = ec["robot"]
    effort = np.array(robot["dof_effort_limit_list"])  # in robot["dof_names"] order
    effort = effort[[robot["dof_names"].index(j) for j in joints]]
    ctl = robot["control"]
    scale = ctl["action_scale"] * effort / kp if ctl["action_scales_by_effort_limit_over_p_gain"] else None
    default = np.array([robot["init_state"]["default_joint_angles"][j] for j in joints])
    sim = ec["simulator"]["config"]["sim"]
    return {"session": m, "joints": joints, "kp": kp, "kd": kd, "scale": scale, "default": default,
            "sim_dt": 1.0 / sim["fps"], "decimation": sim["control_decimation"]}


def yaw(R: np.ndarray) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot6(R: np.ndarray) -> np.ndarray:
    """The first two columns, row by row: [R00, R01, R10, R11, R20, R21] (all three formats' convention)."""
    return R[:, :2].reshape(-1)


def quat_xyzw_to_mat(q: np.ndarray) -> np.ndarray:
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.array([q[3], q[0], q[1], q[2]], float))
    return R.reshape(3, 3)


def episode(s: dict, seed: int, frames: int) -> dict:
    """One run: hold frame 0 for HOLD_S, then `frames` frames; falls and tracking errors."""
    n = len(s["joints"])
    c = PolicyContract(joint_names=s["joints"], default_pos=s["default"].tolist(), kp=s["kp"].tolist(),
                       kd=s["kd"].tolist(), terms=[Term("base_ang_vel")], action_scale=s["scale"].tolist(),
                       action_clip=CLIP, sim_dt=s["sim_dt"], decimation=s["decimation"], obs_input="obs",
                       action_output="actions")
    env = G1Env(c, make_terrain("flat", 0.0, seed=seed), EnvConfig())
    rng = np.random.default_rng(seed)
    env.reset(0, heading=float(rng.uniform(-0.1, 0.1)), joint_offsets=rng.uniform(-0.05, 0.05, n))
    m, d = env.model, env.data
    torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
    sess = s["session"]
    obs = np.zeros((1, 154), np.float32)
    t_in = np.zeros((1, 1), np.float32)
    ref = sess.run(None, {"obs": obs, "time_step": t_in})  # the reference at frame 0 (actions unused)
    names = [o.name for o in sess.get_outputs()]
    out = dict(zip(names, ref, strict=True))
    yaw_off = yaw(d.xmat[torso].reshape(3, 3)) - yaw(quat_xyzw_to_mat(out["ref_quat_xyzw"][0]))
    last = np.zeros(n)
    hold = int(round(HOLD_S / c.control_dt))
    errs, spread, anchor, fell_at, t0 = [], [], [], None, time.perf_counter()
    p_rob0, p_ref0 = d.xpos[torso].copy(), out["ref_pos_xyz"][0].astype(float)
    for k in range(hold + frames):
        step = max(0, k - hold)
        q, dq = env.qpos[0, env._qpos], env.joint_vel[0]
        r_ref = rz(yaw_off) @ quat_xyzw_to_mat(out["ref_quat_xyzw"][0])
        ori = rot6(d.xmat[torso].reshape(3, 3).T @ r_ref)
        obs[0] = np.concatenate([last, env.base.ang_vel_body[0], q - s["default"], dq, out["joint_pos"][0],
                                 out["joint_vel"][0], ori])
        if k > hold:  # the robot against the frame it was last shown; the clip's own reach from the default
            errs.append(float(np.abs(q - out["joint_pos"][0]).mean()))
            spread.append(float(np.abs(out["joint_pos"][0] - s["default"]).mean()))
            ref_p = rz(yaw_off) @ (out["ref_pos_xyz"][0] - p_ref0)  # the clip's torso path, re-headed, from the start
            anchor.append(np.abs(d.xpos[torso] - p_rob0 - ref_p))
        t_in[0, 0] = step
        out = dict(zip(names, sess.run(None, {"obs": obs, "time_step": t_in}), strict=True))
        a = np.clip(out["actions"][0], -CLIP, CLIP)
        last = a.astype(float)
        env.step(a[None, :].astype(np.float32))
        if env.fallen()[0]:
            fell_at = k - hold
            break
    an = np.array(anchor) if anchor else np.zeros((1, 3))
    return {"seed": seed, "fell_at_frame": fell_at, "completed": fell_at is None,
            "joint_error_rad": float(np.mean(errs)) if errs else None,
            "clip_from_default_rad": float(np.mean(spread)) if spread else None,
            "torso_xy_error_m": {"mean": float(np.linalg.norm(an[:, :2], axis=1).mean()),
                                 "max": float(np.linalg.norm(an[:, :2], axis=1).max())},
            "torso_height_error_m": {"mean": float(an[:, 2].mean()), "max": float(an[:, 2].max())},
            "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("onnx")
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--seed", type=int, default=601)
    ap.add_argument("--frames", type=int, default=6574)
    ap.add_argument("--out")
    a = ap.parse_args()
    s = spec(a.onnx)
    rows = []
    for i in range(a.episodes):
        rows.append(episode(s, a.seed + i, a.frames))
        print(json.dumps(rows[-1]), flush=True)
    res = {"onnx": Path(a.onnx).name, "frames": a.frames, "hold_s": HOLD_S, "episodes": rows,
           "completed": sum(r["completed"] for r in rows)}
    print(f"completed {res['completed']} of {len(rows)}")
    if a.out:
        Path(a.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
