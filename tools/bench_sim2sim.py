"""Benchmark: the full sim2sim loop against raw physics over the same steps, in one process.

Raw physics replays, open loop, the joint targets the full loop produced, from the same initial
state, so MuJoCo integrates the same trajectory (same contacts) with nothing else around it.
Prints per-step times, the ratio full / raw and the real-time factor of the full loop.

    python tools/bench_sim2sim.py [--policy FILE.onnx --contract FILE.toml] [--steps 1000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy import contract as contract_mod
from cmr_deploy.commands import CommandRanges, sample_schedule
from cmr_deploy.env import G1Env
from cmr_deploy.metrics import EpisodeRecord
from cmr_deploy.policy import OnnxPolicy
from cmr_deploy.terrain import make_terrain

ROOT = Path(__file__).resolve().parent.parent
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = ROOT / "tests" / "fixtures" / "teacher_g1_29dof.toml"


def full_loop(env: G1Env, policy: OnnxPolicy, cmds: np.ndarray) -> tuple[float, np.ndarray]:
    """Seconds for the loop (observe, policy, step, metrics record, fall check) and the ctrl log."""
    env.reset()
    policy.reset()
    rec = EpisodeRecord(len(cmds), env.n_joints, env.n_actions)
    rec.start(env.base_qpos)
    ctrl = np.zeros((len(cmds), env.model.nu))
    t0 = time.perf_counter()
    for t in range(len(cmds)):
        obs = env.observe(cmds[t])
        action, _ = policy(obs)
        env.step(action)
        rec.add(cmds[t], env.base_qpos, env.base_qvel, env.joint_torque, env.joint_vel, action)
        env.fallen()
        ctrl[t] = env.data.ctrl
    return time.perf_counter() - t0, ctrl


def raw_physics(env: G1Env, ctrl: np.ndarray) -> float:
    """Seconds for the same substeps with the recorded controls and nothing else."""
    env.reset()
    m, d, n = env.model, env.data, env.contract.decimation
    t0 = time.perf_counter()
    for c in ctrl:
        d.ctrl[:] = c
        mujoco.mj_step(m, d, nstep=n)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=TEACHER)
    ap.add_argument("--contract", type=Path, default=TEACHER_TOML)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    if not args.policy.is_file():
        raise SystemExit(f"error: policy file not found: {args.policy} (give --policy and --contract)")
    contract = contract_mod.load_toml(args.contract) if args.contract else None
    policy = OnnxPolicy(args.policy, contract)
    env = G1Env(policy.contract, make_terrain("flat"))
    cmds = sample_schedule(np.random.default_rng(0), args.steps, 200, CommandRanges())
    full, raw = [], []
    for _ in range(args.repeats):
        tf, ctrl = full_loop(env, policy, cmds)
        tr = raw_physics(env, ctrl)
        full.append(tf)
        raw.append(tr)
    tf, tr = min(full), min(raw)  # least-disturbed repeat of each
    us = 1e6 / args.steps
    print(
        f"steps per repeat      {args.steps} policy steps x {env.contract.decimation} substeps, {args.repeats} repeats"
    )
    print(f"raw physics           {tr * us:8.1f} us / policy step")
    print(f"full loop             {tf * us:8.1f} us / policy step")
    print(f"ratio full / raw      {tf / tr:8.2f}   (target <= 1.5)")
    print(f"real-time factor      {args.steps * env.dt / tf:8.1f}x  (target >= 60x, one core)")


if __name__ == "__main__":
    main()
