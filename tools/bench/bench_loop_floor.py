"""How little per-step Python can a single episode need? The teacher on flat ground, no noise, at
batch 1: sim2sim's full loop against a loop written by hand for this one contract (each term
written straight into the policy's input buffer, the gait clock's sin and cos from a table, the
record as one concatenate, a fall check on two numbers) and raw physics over the same steps.

The hand loop must reproduce the full loop's trajectory bit for bit (checked: the same final
MuJoCo state), so both do the same physics and the same policy calls; what differs is only the
Python and numpy around them. A measurement for the evaluation loop's design (issue 15's
batch-1 target), not a second loop: nothing else uses it.

    python tools/bench/bench_loop_floor.py [--steps 1000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco
import numpy as np
from bench_sim2sim import TEACHER, TEACHER_TOML, initial_state, raw_physics, recorded_controls

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.evaluate.episodes import _Slots, run_episode
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import G1Env
from cmr_deploy.sim.terrain import make_terrain

TERMS = {
    "last_action",
    "base_ang_vel",
    "command_ang_vel",
    "command_lin_vel",
    "cos_phase",
    "dof_pos",
    "dof_vel",
    "projected_gravity",
    "sin_phase",
}


def hand_loop(env: G1Env, policy: OnnxPolicy, cfg: RunConfig, steps: int) -> tuple[float, np.ndarray]:
    """(seconds, final qpos) of episode 0 stepped by the hand-written loop."""
    sl = _Slots(env, policy, cfg, [0])
    sl.start(0)
    c = policy.contract
    m, d = env.model, env.data
    qpos, qvel, ctrl, force = d.qpos, d.qvel, d.ctrl, d.actuator_force
    obs = policy.input[0]
    at = {k: slice(*v) for k, v in c.term_slices().items()}
    scale = {t.name: np.asarray(t.scale, float) for t in c.terms}
    qa, va = env.qadr, env.vadr
    ph = env.clock.offsets + np.arange(steps + 1)[:, None] * env.clock.dphi  # the clock never stands here
    sin_t, cos_t = np.sin(ph), np.cos(ph)
    cmds, sel, act, jq, jv = sl.cmds[0], env._act_action, env._act, env._qpos, env._dof
    default, last, r9 = env.default, np.zeros(env.n_actions), np.zeros(9)
    record = np.zeros((steps, 3 + 7 + 6 + 2 * env.n_joints + env.n_actions))
    t0 = time.perf_counter()
    for t in range(steps):
        cmd = cmds[t]
        obs[at["last_action"]] = last
        np.multiply(qvel[va + 3 : va + 6], scale["base_ang_vel"], out=obs[at["base_ang_vel"]])
        obs[at["command_ang_vel"]] = cmd[2:3]
        obs[at["command_lin_vel"]] = cmd[:2]
        obs[at["cos_phase"]] = cos_t[t]
        obs[at["sin_phase"]] = sin_t[t]
        np.subtract(qpos[jq], default, out=obs[at["dof_pos"]])
        np.multiply(qvel[jv], scale["dof_vel"], out=obs[at["dof_vel"]])
        mujoco.mju_quat2Mat(r9, qpos[qa + 3 : qa + 7])
        np.negative(r9[6:9], out=obs[at["projected_gravity"]])  # -(third row of R): gravity in the body frame
        action = policy.run()[0][0]
        if not math.isfinite(action.sum()):
            break
        ctrl[sel] = action
        mujoco.mj_step(m, d, nstep=env.decimation)
        last[:] = action
        np.concatenate((cmd, qpos[qa : qa + 7], qvel[va : va + 6], force[act], qvel[jv], action), out=record[t])
        if qpos[qa + 2] < env.cfg.fall_height or abs(r9[6]) > math.sin(env.cfg.fall_tilt):  # last step's pitch
            break
    return time.perf_counter() - t0, qpos.copy()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    if not TEACHER.is_file():
        raise SystemExit(f"error: teacher not found: {TEACHER}")
    policy = OnnxPolicy(TEACHER, contract_mod.load_toml(TEACHER_TOML))
    if {t.name for t in policy.contract.terms} != TERMS or policy.contract.history:
        raise SystemExit("error: the hand loop is written for the teacher's nine terms")
    env = G1Env(policy.contract, make_terrain("flat"))
    cfg = RunConfig(episodes=1, duration=args.steps * env.dt, seed=0)
    ctrl, start = recorded_controls(env, policy, cfg), initial_state(env, policy, cfg)
    full, hand, raw = [], [], []
    for _ in range(args.repeats):  # interleaved, so all see the same machine conditions
        t0 = time.perf_counter()
        run_episode(env, policy, cfg, 0)
        full.append(time.perf_counter() - t0)
        q_full = env.data.qpos.copy()
        seconds, q_hand = hand_loop(env, policy, cfg, args.steps)
        hand.append(seconds)
        if not np.array_equal(q_full, q_hand):
            raise SystemExit("error: the hand loop left the full loop's trajectory (its final state differs)")
        raw.append(raw_physics(env, ctrl, start))
    us, r = 1e6 / args.steps, min(raw)
    print(f"raw physics {r * us:.1f} us per step; the hand loop and the full loop end in the same state")
    for name, t in (("hand-written loop", min(hand)), ("full loop (run_episodes)", min(full))):
        print(f"{name:26s} {t * us:7.1f} us per step, full / raw {t / r:.2f}")


if __name__ == "__main__":
    main()
