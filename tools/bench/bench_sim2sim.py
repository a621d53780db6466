"""Benchmark: the full sim2sim loop against raw physics over the same steps, in one process.

The full loop is sim2sim's own `run_episodes` (observation, ONNX policy, actuation, metrics record,
fall check, the episode's metrics) on a batch of n instances that all run episode 0 (so each
follows the same trajectory). Raw physics replays, open loop, the controls episode 0 produced, from
the same initial state, so MuJoCo integrates the same trajectory (same contacts) with nothing else
around it: on one MjData, and on the batch's n MjData stepped in turn (the physics a batch must
do, its data sets sharing the caches). Prints, per batch size, the time per episode-step (full
loop time / (n x steps)), the ratios full / raw (both) and the real-time factor per core. Then
the policy call alone at batch 1 (one onnxruntime run, as the loop makes it): back to back (its
weights stay in the cache) and after a 32 MB copy (as after a physics step, which evicts them),
beside the size of its weights: a single episode pays the cold call every step.

    python tools/bench/bench_sim2sim.py [--policy FILE.onnx --contract FILE.toml] [--steps 1000] [--repeats 5]
        [--batch 1 8 16]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.core.robot_file import TEACHER_CONTRACT
from cmr_deploy.evaluate.episodes import _Slots, run_episode, run_episodes
from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.sim.env import G1Env
from cmr_deploy.sim.terrain import make_terrain

ROOT = Path(__file__).resolve().parents[2]
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = TEACHER_CONTRACT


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
    """Seconds for sim2sim's own episode loop (run_episodes, as cmr-sim2sim runs it) with every
    instance on episode 0. The episode is deterministic (fixed seed, no noise), so every instance
    and repeat follows the recorded trajectory."""
    t0 = time.perf_counter()
    for r in run_episodes(env, policy, cfg, [0] * env.n):
        if r.failure:
            raise SystemExit(f"error: the batched episode did not complete ({r.failure})")
    return time.perf_counter() - t0


def initial_state(env: G1Env, policy: OnnxPolicy, cfg: RunConfig) -> np.ndarray:
    """Episode 0's initial MuJoCo state, spawned as sim2sim spawns it (heading and joint jitter)."""
    _Slots(env, policy, cfg, [0]).start(0)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.zeros(mujoco.mj_stateSize(env.model, spec))
    mujoco.mj_getState(env.model, env.data, state, spec)
    return state


def raw_physics(env: G1Env, ctrl: np.ndarray, start: np.ndarray) -> float:
    """Seconds per instance for the same substeps with the recorded controls and nothing else: each
    of `env`'s n MjData from episode 0's initial state `start` (so the full loop's trajectory),
    stepped in turn as the loop steps them (n data sets share the caches: the physics a batch of n
    must do); per episode-step after / steps."""
    m, nstep = env.model, env.contract.decimation
    for d in env.datas:
        mujoco.mj_setState(m, d, start, mujoco.mjtState.mjSTATE_INTEGRATION)
        mujoco.mj_forward(m, d)
    t0 = time.perf_counter()
    for c in ctrl:
        for d in env.datas:
            d.ctrl[:] = c
            mujoco.mj_step(m, d, nstep=nstep)
    return (time.perf_counter() - t0) / env.n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", type=Path, default=TEACHER)
    ap.add_argument("--contract", type=Path, help="sidecar TOML (default: the teacher's, for the teacher)")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--batch", type=int, nargs="+", default=[1, 8, 16])
    args = ap.parse_args()
    if not args.policy.is_file():
        raise SystemExit(f"error: policy file not found: {args.policy} (give --policy and --contract)")
    if args.contract is None and args.policy == TEACHER:
        args.contract = TEACHER_TOML
    contract = contract_mod.load_toml(args.contract) if args.contract else None
    policy = OnnxPolicy(args.policy, contract)
    if not policy.batchable and max(args.batch) > 1:
        raise SystemExit(f"error: {args.policy} has a fixed batch dimension; give --batch 1")
    one = G1Env(policy.contract, make_terrain("flat"))
    cfg = RunConfig(episodes=1, duration=args.steps * one.dt, seed=0)
    ctrl = recorded_controls(one, policy, cfg)
    start = initial_state(one, policy, cfg)
    print(
        f"steps per repeat      {args.steps} policy steps x {one.contract.decimation} substeps, {args.repeats} repeats"
    )
    for n in args.batch:
        env = G1Env(policy.contract, make_terrain("flat"), n=n)
        full, raw, raw_n = [], [], []
        for _ in range(args.repeats):  # interleaved, so all see the same machine conditions
            full.append(full_loop(env, policy, cfg) / n)
            raw.append(raw_physics(one, ctrl, start))
            raw_n.append(raw_physics(env, ctrl, start))
        tf, tr, tn = min(full), min(raw), min(raw_n)  # least-disturbed repeat of each
        us = 1e6 / args.steps
        print(
            f"batch {n:3d}: raw physics {tr * us:7.1f} us (the batch's own {tn * us:7.1f} us), full loop "
            f"{tf * us:7.1f} us per episode-step; ratio full / raw {tf / tr:5.2f} (/ the batch's {tf / tn:5.2f}); "
            f"real-time factor {args.steps * one.dt / tf:6.1f}x per core"
        )
    import onnx

    size = sum(int(np.prod(t.dims)) * 4 for t in onnx.load(str(args.policy)).graph.initializer) / 1e6
    warm, cold = policy_call(policy)
    print(f"policy call, batch 1: {warm * 1e6:.1f} us warm, {cold * 1e6:.1f} us cold; weights {size:.2f} MB (fp32)")


def policy_call(policy: OnnxPolicy, repeats: int = 300) -> tuple[float, float]:
    """(warm, cold) median seconds of one batch-1 policy call; cold: after evicting the caches."""
    policy.set_batch(1)
    big, dst = np.ones(8_000_000, np.float32), np.zeros(8_000_000, np.float32)  # 32 MB, beyond L2
    warm, cold = [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        policy.run()
        warm.append(time.perf_counter() - t0)
    for _ in range(repeats // 3):
        np.copyto(dst, big)
        t0 = time.perf_counter()
        policy.run()
        cold.append(time.perf_counter() - t0)
    return float(np.median(warm)), float(np.median(cold))


if __name__ == "__main__":
    main()
