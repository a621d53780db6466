"""A motion-tracking policy playing its clip in the simulator (`policy.motion.Clip`), as holosoma_inference's
sim-to-sim flow runs it, on a terrain, under a noise case and the reality-gap axes (pushes, IMU biases,
gains, latency: `sim.perturb`) where given: the robot stands at the default pose, the policy starts with
the clip's clock pinned at frame 0 for `hold_s` (it brings the robot to the clip's first pose), then the
clock advances one frame per control period. Each step observes the reference the previous call returned
(the one-tick lag of holosoma's wbt policy); the reference anchor is re-headed to the robot's heading at the start (yaw
only). An episode ends at the clip's end (or after `seconds` of it), at a fall (`G1Env.fallen`), or where
the policy's own training rule ends an episode that lost the clip (`clip_termination`: Isaac Lab's tracking
terminations, or holosoma's).

Metrics per episode: completed (played to its end), how it ended and at which frame; success (completed, the
anchor's height within SUCCESS_HEIGHT_M of the reference's throughout); mean |q - q_ref| (rad) and
|dq - dq_ref| (rad/s); the anchor's height error (mean, max, m), horizontal drift from the re-headed reference
path (mean, max, m) and orientation error (mean, rad); the joints' mean mechanical power sum |tau dq| (W);
MPJPE (m, mean over the tracked bodies and steps of each body's distance from its reference): global (the
clip re-headed and started where the robot's anchor started, as for the drift) and root-relative (each body
from the anchor, the clip's re-headed). A model that outputs only its anchor gives no other body: MPJPE
None, with the reason."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate import clip_termination
from cmr_deploy.evaluate.episodes import episode_rngs
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.motion import WAIST, Clip, Playback, anchor_rotation, placed
from cmr_deploy.policy.motion_file import clip_for
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import EnvConfig, G1Env
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.perturb import Perturbation
from cmr_deploy.sim.terrain import make_terrain

SUCCESS_HEIGHT_M = 0.25  # the anchor's height error a successful episode stays within (issue #60)


@dataclass
class ClipRun:
    """What a clip's evaluation plays: episodes, seed, the seconds of the clip (None: all of it), the hold
    at frame 0 (s), the start's jitter (heading rad, joints rad, uniform +-), the terrain and its
    difficulty, the observation noise (None: exact) and the reality-gap axes. What a walker's run has too
    defaults to RunConfig's (declared there once)."""

    episodes: int = RunConfig.episodes
    seed: int = RunConfig.seed
    seconds: float | None = None
    hold_s: float = 2.0
    yaw_jitter: float = RunConfig.spawn_yaw_jitter
    joint_jitter: float = RunConfig.spawn_joint_jitter
    terrain: str = RunConfig.terrain
    difficulty: float = RunConfig.difficulty
    noise: NoiseConfig | None = None
    perturb: Perturbation = field(default_factory=Perturbation)
    motion: Path | None = None  # a mimic policy's motion CSV (policy.motion_file), and its rate
    motion_fps: float | None = None


def setup(policy: OnnxPolicy, run: ClipRun, robot=None) -> tuple:
    """What a clip's episodes share: (env, clip, MuJoCo ids of the anchor and the tracked bodies, frames)."""
    c = policy.contract
    clip = clip_for(policy.session, c, str(policy.path), run.motion, run.motion_fps)
    frames = clip.frames if run.seconds is None else min(clip.frames, max(1, int(round(run.seconds / c.control_dt))))
    env_cfg = EnvConfig(robot=robot, perturb=run.perturb) if robot else EnvConfig(perturb=run.perturb)
    env = G1Env(c, make_terrain(run.terrain, run.difficulty, seed=run.seed), env_cfg, run.noise)
    anchor = mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, c.motion.anchor_body)
    if anchor < 0:
        raise CmrError(f"{policy.path}: motion anchor body '{c.motion.anchor_body}' is not in the robot file")
    bodies = [mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in c.motion.body_names]
    if -1 in bodies:
        missing = c.motion.body_names[bodies.index(-1)]
        raise CmrError(f"{policy.path}: motion body '{missing}' (of body_names) is not in the robot file")
    ends = [i for i, b in enumerate(c.motion.body_names) if b in clip_termination.END_BODIES]
    rule = clip_termination.rule_for(policy.framework)
    return env, clip, (anchor, np.array(bodies, int) if bodies else None, np.array(ends, int), rule), frames


def episode(shared: tuple, run: ClipRun, index: int, recorder=None, trace=None) -> dict:
    """Episode `index` of a run (its seed run.seed + index): the same in cmr-sim2sim and in a campaign job;
    with a `recorder` (evaluate.record.RerunRecorder), recorded with its reference robot; `trace` (a
    record_clip.ClipTrace) sees each step (the window's)."""
    env, clip, ids, frames = shared
    if recorder is not None and trace is None:
        from cmr_deploy.evaluate.record_clip import ClipTrace

        trace = ClipTrace(env, ids[0])
    out = _episode(env, clip, ids, frames, run, run.seed + index, index, trace)
    if recorder is not None:
        trace.send(recorder, index, f"episode {index} (seed {run.seed + index})")
    return out


def play(policy: OnnxPolicy, run: ClipRun, robot=None, recorder=None, episodes=None) -> dict:
    """Every episode's metrics and their summary, for one motion policy (recorded with a `recorder`);
    `episodes(shared)` plays them another way (the window's: `viewer_clip.watch`) and gives their rows."""
    c = policy.contract
    shared = setup(policy, run, robot)
    if episodes is not None:
        rows = episodes(shared)
    else:
        rows = [episode(shared, run, i, recorder) for i in range(run.episodes)]
    return {"frames": shared[3], "clip_frames": shared[1].frames, "control_dt": c.control_dt, "hold_s": run.hold_s,
            "episodes": rows, "summary": _summary(rows), "action_scale_rule": c.motion.action_scale_rule or None,
            "timing_rule": c.motion.timing_rule or None, "terrain": {"name": run.terrain, "difficulty": run.difficulty},
            "noise": asdict(run.noise) if run.noise else None, "perturb": asdict(run.perturb),
            "perturb_changed": run.perturb.changed()}


def _episode(env: G1Env, clip: Clip, ids: tuple, frames: int, run: ClipRun, seed: int, index: int,
             trace=None) -> dict:
    """One episode from standing: hold frame 0, then `frames` frames; its metrics. The policy sees its anchor
    as the robot does (`anchor_rotation`: the pelvis's rotation and the waist joints); the metrics use the
    simulator's own anchor."""
    c, d = env.contract, env.data
    # MuJoCo body ids: the anchor, the tracked bodies (None: the model gives none); the end bodies' rows among
    # them; the policy's termination rule
    anchor, bodies, ends, rule = ids
    rng = np.random.default_rng(seed)
    env.reset(0, heading=float(rng.uniform(-run.yaw_jitter, run.yaw_jitter)),
              joint_offsets=rng.uniform(-run.joint_jitter, run.joint_jitter, env.n_joints))
    streams = episode_rngs(seed, index)  # the noise's and the perturbation's, as a walker's episode has them
    env.perturb_episode(0, streams["perturb"])
    noise = [streams["noise"]] if run.noise is not None else None
    act = np.zeros((1, env.n_actions), np.float32)
    hold = int(round(run.hold_s / c.control_dt))
    play = Playback(clip, frames, hold)
    waist = [c.joint_names.index(j) for j in WAIST] if c.motion.anchor_body == "torso_link" else None
    knows_pos = "motion_anchor_pos_b" in {t.name for t in c.terms}  # trained with the base's position estimated
    p_rob0, p_ref0 = d.xpos[anchor].copy(), play.ref0["anchor_pos"]
    err = {k: [] for k in ("q", "dq", "z", "xy", "ori", "power", "mpjpe", "mpjpe_rel")}
    fell = lost = None
    while not play.done:
        mujoco.mj_kinematics(env.model, d)  # the bodies at this instant's qpos (mj_step leaves them a substep old)
        q = env.qpos[0, env._qpos]
        seen = anchor_rotation(c.motion.anchor_body, env.imu_rot()[0], None if waist is None else q[waist])
        values = {**env.sense(np.zeros((1, 3))), **play.terms(seen, d.xpos[anchor] if knows_pos else None)}
        obs = env.obs_builder.build(env.perceive(values, noise))
        if play.k > hold:  # the robot against the frame it was shown
            head, R = play.head, d.xmat[anchor].reshape(3, 3)
            e = _track(env, R, head, play.ref, d.xpos[anchor], p_rob0, p_ref0, err)
            end_err = None
            if bodies is not None:
                _bodies(d.xpos[bodies], d.xpos[anchor], head, play.ref, p_rob0, p_ref0, err)
                ref = play.ref
                end_err = clip_termination.end_errors(d.xpos[bodies[ends]], d.xpos[anchor], ref["bodies_pos"][ends],
                                                      ref["anchor_pos"], head, p_rob0[2] - p_ref0[2])
            lost = clip_termination.lost(rule, e[2], R, head @ play.ref["anchor_rot"], end_err)
            if lost:
                lost = (play.frame, lost)
                break
        if trace is not None:
            trace.step(play.ref, play.head, p_rob0, p_ref0)
        frame = play.frame
        a = play.act(obs[0])
        act[0] = a if c.action_clip is None else np.clip(a, -c.action_clip, c.action_clip)
        env.step(act)
        if env.fallen()[0]:
            fell = frame
            break
    return _metrics(err, fell, lost, seed, index)


def _track(env, R: np.ndarray, head: np.ndarray, ref: dict, pos: np.ndarray, p_rob0, p_ref0, err: dict):
    """This step's tracking errors, appended to `err`: the robot's anchor at (pos, R), the clip's re-headed
    by `head`; the anchor's position error (3,), m."""
    q, dq = env.qpos[0, env._qpos], env.joint_vel[0]
    err["q"].append(float(np.abs(q - ref["joint_pos"]).mean()))
    err["dq"].append(float(np.abs(dq - ref["joint_vel"]).mean()))
    e = pos - placed(ref["anchor_pos"], p_ref0, p_rob0, head)  # from the clip's anchor path, from its start
    err["z"].append(abs(float(e[2])))
    err["xy"].append(float(np.hypot(e[0], e[1])))
    rel = R.T @ head @ ref["anchor_rot"]
    err["ori"].append(math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1.0) / 2.0))))  # the rotation's angle
    err["power"].append(float(np.abs(env.joint_torque[0] * dq).sum()))
    return e


def _bodies(x: np.ndarray, x_anchor, head: np.ndarray, ref: dict, p_rob0, p_ref0, err: dict) -> None:
    """This step's MPJPE, global and root-relative, appended to `err`: the tracked bodies at x (B, 3)."""
    r = ref["bodies_pos"]
    err["mpjpe"].append(float(np.linalg.norm(x - placed(r, p_ref0, p_rob0, head), axis=1).mean()))
    rel = x - placed(r, ref["anchor_pos"], x_anchor, head)  # each body from the anchor, the clip's re-headed
    err["mpjpe_rel"].append(float(np.linalg.norm(rel, axis=1).mean()))


def _metrics(err: dict, fell: int | None, lost: tuple | None, seed: int, index: int) -> dict:
    mean = lambda k: float(np.mean(err[k])) if err[k] else None  # noqa: E731
    top = lambda k: float(np.max(err[k])) if err[k] else None  # noqa: E731
    completed = fell is None and lost is None
    ended = "clip end" if completed else ("fall" if fell is not None else lost[1])
    return {"index": index, "seed": seed, "completed": completed, "ended": ended,
            "ended_at_frame": None if completed else (fell if fell is not None else lost[0]), "fell_at_frame": fell,
            "success": bool(completed and (top("z") or 0.0) <= SUCCESS_HEIGHT_M),
            "joint_pos_error_rad": mean("q"), "joint_vel_error_rad_s": mean("dq"),
            "anchor_height_error_m": {"mean": mean("z"), "max": top("z")},
            "anchor_xy_error_m": {"mean": mean("xy"), "max": top("xy")},
            "anchor_orientation_error_rad": mean("ori"), "joint_power_w": mean("power"),
            **_mpjpe(err, mean)}


def _mpjpe(err: dict, mean) -> dict:
    if not err["mpjpe"]:
        return {"mpjpe_m": None, "mpjpe_m_null_reason": "the model gives its anchor's reference only, no other body"}
    return {"mpjpe_m": {"global": mean("mpjpe"), "root_relative": mean("mpjpe_rel")}}


def _summary(rows: list[dict]) -> dict:
    """Counts, and the mean over episodes of each figure (with its standard error)."""
    def stat(get) -> dict:
        v = np.array([x for x in map(get, rows) if x is not None], float)
        if v.size == 0:
            return {"mean": None, "se": None}
        return {"mean": float(v.mean()), "se": float(v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else 0.0}

    return {"episodes": len(rows), "completed": sum(r["completed"] for r in rows),
            "success": sum(r["success"] for r in rows),
            "joint_pos_error_rad": stat(lambda r: r["joint_pos_error_rad"]),
            "anchor_height_error_m": stat(lambda r: r["anchor_height_error_m"]["max"]),
            "anchor_xy_error_m": stat(lambda r: r["anchor_xy_error_m"]["mean"]),
            "anchor_orientation_error_rad": stat(lambda r: r["anchor_orientation_error_rad"]),
            "joint_power_w": stat(lambda r: r["joint_power_w"]),
            "mpjpe_m": stat(lambda r: (r["mpjpe_m"] or {}).get("global")),
            "mpjpe_root_relative_m": stat(lambda r: (r["mpjpe_m"] or {}).get("root_relative"))}
