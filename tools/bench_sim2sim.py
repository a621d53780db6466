"""Benchmark: the full sim2sim loop against raw physics over the same steps, in one process.

The full loop is sim2sim's own `run_episode` (observation, ONNX policy, actuation, metrics record,
fall check, the episode's metrics). Raw physics replays, open loop, the controls it produced, from
the same initial state, so MuJoCo integrates the same trajectory (same contacts) with nothing else
around it.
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
from cmr_deploy.env import G1Env
from cmr_deploy.policy import OnnxPolicy
from cmr_deploy.sim2sim import RunConfig, run_episode
from cmr_deploy.terrain import make_terrain

ROOT = Path(__file__).resolve().parent.parent
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = ROOT / "tests" / "fixtures" / "teacher_g1_29dof.toml"


def recorded_controls(env: G1Env, policy: OnnxPolicy, cfg: RunConfig) -> np.ndarray:
    """The ctrl vector of every step of sim2sim's episode loop (one untimed run with a callback)."""
    n = int(round(cfg.duration / env.dt))
    ctrl = np.zeros((n, env.model.nu))
    k = [0]

    def keep(e, obs, action, latent):
        ctrl[k[0]] = e.data.ctrl
        k[0] += 1

    r = run_episode(env, policy, cfg, 0, on_step=keep)
    if r.failure:
        raise SystemExit(f"error: the policy did not complete the benchmark episode ({r.failure})")
    return ctrl


def full_loop(env: G1Env, policy: OnnxPolicy, cfg: RunConfig) -> float:
    """Seconds for sim2sim's own episode loop (run_episode, exactly as cmr-sim2sim runs it). The
    episode is deterministic (fixed seed, no noise), so every repeat follows the recorded trajectory."""
    t0 = time.perf_counter()
    run_episode(env, policy, cfg, 0)
    return time.perf_counter() - t0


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
    ap.add_argument("--contract", type=Path, help="sidecar TOML (default: the teacher's, for the teacher)")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    if not args.policy.is_file():
        raise SystemExit(f"error: policy file not found: {args.policy} (give --policy and --contract)")
    if args.contract is None and args.policy == TEACHER:
        args.contract = TEACHER_TOML
    contract = contract_mod.load_toml(args.contract) if args.contract else None
    policy = OnnxPolicy(args.policy, contract)
    env = G1Env(policy.contract, make_terrain("flat"))
    cfg = RunConfig(episodes=1, duration=args.steps * env.dt, seed=0)
    ctrl = recorded_controls(env, policy, cfg)
    full, raw = [], []
    for _ in range(args.repeats):  # interleaved, so both see the same machine conditions
        tf = full_loop(env, policy, cfg)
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
