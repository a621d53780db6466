"""Training throughput against the physics ceiling, on the same cores in one run; optionally the
wall-clock to a walking CMR student.

    python tools/bench/bench_train.py [--iterations 60] [--seconds 10] [--lcp] [--collection-heavy] [--also=--keep-up]
        [--walk-minutes 20] [--chunk-minutes 3] [--walk-options= --walk-options="--steps 8 --updates 4"]

(a) raw physics (before (b) and again after (c): the machine's speed drifts; the ratios use the
    mean): open-loop replay of the controls the teacher produced in one 20 s episode on each
    training terrain (flat; uneven at difficulty 0.3), the project's G1 with 4 substeps per policy
    step, one process per core; policy steps per second summed over the cores, per terrain, and for
    cmr-train's mix (half its environments on each: the harmonic mean);
(b) collection: samples per second of cmr-train's environments with the teacher acting, alone: its
    64 environments (default groups of 16, the teacher acting and labelling, the CMR student's twin
    observations built) on two rollout processes (`learn.workers.serve`) asked for rollouts back to back
    with no learner beside them; the median over iterations of samples / the slowest worker's
    rollout time. Also reported: the median of cmr-train's own `collect_per_s` while it trains
    (each collector's samples over its own rollout time, summed; the learner takes its share of
    the cores then);
(c) end-to-end: samples per second of `cmr-train --method cmr` with its default settings over
    `--iterations` iterations (wall clock of the training loop); with --lcp also `--method lcp`, with
    --also OPTIONS also `--method cmr OPTIONS`;
(d) with --walk-minutes M: `cmr-train --method cmr` from scratch in 3-minute chunks (--resume;
    --chunk-minutes), each chunk followed by a check: 16 episodes x 20 s of random commands on flat and on uneven
    (difficulty 0.5) under noise case I, seed 1; it passes with <= 1/16 falls on both and
    tracking_error_lin <= 1.25x the teacher's on the same episodes. Reports the training wall-clock
    at the first pass (checks and exports not counted) and confirms it on seed 2. Each
    --walk-options string (cmr-train options; "" = its defaults) gets its own run from scratch, so
    settings are compared on wall-clock to the same quality.
Needs ../shared/teachers/ppo_g1_29dof.onnx. Run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cmr_deploy.core.robot_file import TEACHER_CONTRACT
from cmr_deploy.learn.student_contract import cmr_observation

ROOT = Path(__file__).resolve().parents[2]
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = TEACHER_CONTRACT
TERRAINS = (("flat", 0.5), ("uneven", 0.3))
CHUNK_MIN = 3.0


def raw_physics(job: tuple[str, float, float]) -> float:
    """Policy steps per second of open-loop physics in this process: the controls of one teacher
    episode (20 s of random commands, no noise, seed 0), replayed from its initial state so MuJoCo
    integrates the same trajectory with nothing around it."""
    import mujoco
    from bench_sim2sim import initial_state, recorded_controls  # tools/, beside this script

    from cmr_deploy.core import contract
    from cmr_deploy.evaluate.episodes import make_env
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy

    terrain, difficulty, seconds = job
    pol = OnnxPolicy(TEACHER, contract.load_toml(TEACHER_TOML))
    cfg = RunConfig(episodes=1, duration=20.0, seed=0, terrain=terrain, difficulty=difficulty)
    env = make_env(pol.contract, cfg)
    ctrl = recorded_controls(env, pol, cfg)
    start = initial_state(env, pol, cfg)  # episode 0's, spawned as sim2sim spawns it
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    m, d = env.model, env.data
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        mujoco.mj_setState(m, d, start, spec)
        mujoco.mj_forward(m, d)
        for c in ctrl:
            d.ctrl[:] = c
            mujoco.mj_step(m, d, nstep=env.decimation)
        steps += len(ctrl)
    return steps / (time.perf_counter() - t0)


def cmr_train(args: list[str], timeout: float | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.train import main; main()", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


def throughput(method: str, iterations: int, extra: list[str] | None = None) -> tuple[float, float, float]:
    """(end-to-end, median collection, median physics) samples/s of cmr-train with its defaults (and
    `extra` options); physics: its `physics_per_s`, MuJoCo's rate on the states training visits."""
    with tempfile.TemporaryDirectory() as tmp:
        args = ["--method", method, "--iterations", str(iterations), "--out", str(Path(tmp) / "b.pt"), *(extra or [])]
        r = cmr_train(args)
    if r.returncode != 0:
        raise SystemExit(r.stderr.strip().splitlines()[-1] if r.stderr.strip() else "cmr-train failed")
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith(f"[{method}] it ")]
    collect = [float(m.group(1)) for ln in lines if (m := re.search(r"collect_per_s ([\d.e+]+)", ln))]
    physics = [float(m.group(1)) for ln in lines if (m := re.search(r"physics_per_s ([\d.e+]+)", ln))]
    end = [float(m.group(1)) for ln in lines if (m := re.search(r" samples \d+ (\d+)/s", ln))]
    return end[-1], float(np.median(collect[1:] or collect)), float(np.median(physics[1:] or physics))


def collection_alone(iterations: int) -> float:
    """(b): median samples/s of cmr-train's 64 environments (its default groups) with the teacher
    acting (beta 1) and no learner: on two rollout processes of 32 (the layout that keeps both cores
    collecting; cmr-train itself steps 16 of them in the learner's process, between its updates), each
    iteration's samples / the slowest worker's rollout time."""
    import torch

    from cmr_deploy.core import contract as C
    from cmr_deploy.learn.config import TrainConfig
    from cmr_deploy.learn.distill_runner import start_workers
    from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig
    from cmr_deploy.learn.workers import stop as stop_workers

    cfg = TrainConfig(workers=2, learner_envs=0)
    student_c = cmr_observation(C.load_toml(cfg.teacher_contract), history=cfg.history)
    model = ActorCritic(ArchConfig.from_contract("cmr", student_c))
    weights = torch.nn.utils.parameters_to_vector(model.parameters()).detach().numpy()
    pipes, procs = start_workers(cfg)
    rates = []
    try:
        for _ in range(iterations):
            for pipe in pipes:
                pipe.send((1.0, weights))
            res = [pipe.recv() for pipe in pipes]
            rates.append(cfg.envs * cfg.steps / max(r["worker_s"] for r in res))
    finally:
        stop_workers(pipes, procs)
    return float(np.median(rates[2:] or rates))


def check(policy_path: str, contract: str | None, seed: int) -> dict:
    """Falls and tracking_error_lin on flat and uneven, noise case I, 16 x 20 s."""
    from cmr_deploy.core import contract as C
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.noise import NoiseConfig

    pol = OnnxPolicy(policy_path, C.load_toml(contract) if contract else None)
    out = {}
    for terrain in ("flat", "uneven"):
        cfg = RunConfig(episodes=16, duration=20.0, seed=seed, terrain=terrain, noise=NoiseConfig.from_case("I"))
        res = evaluate(pol, cfg)
        out[terrain] = (int(sum(e["fall_rate"] for e in res["episodes"])), res["summary"]["tracking_error_lin"]["mean"])
    return out


def walk(max_minutes: float, workdir: Path, options: list[str], chunk: float, teacher: dict) -> None:
    """(d): train with cmr-train `options` in chunks, check after each, stop at the first pass."""
    from cmr_deploy.learn.export import export_checkpoint

    label = " ".join(options) or "defaults"
    print(f"(d) cmr-train {label}:", flush=True)
    ckpt = workdir / "walk_cmr.pt"
    total = 0.0
    while total < max_minutes:
        total += chunk
        r = cmr_train(["--method", "cmr", "--minutes", str(total), "--out", str(ckpt), "--resume", *options])
        if r.returncode != 0:
            raise SystemExit(r.stderr.strip().splitlines()[-1])
        lines = [ln for ln in r.stderr.splitlines() if ln.startswith("[cmr] it ")]
        if not lines:  # resumed at its last iteration: the run's --iterations are done
            print(f"(d) training ended at its last iteration within {total - chunk:.1f} min ({label})")
            break
        last = lines[-1]
        it, samples = re.search(r"it (\d+)/", last).group(1), re.search(r" samples (\d+) ", last).group(1)
        wall = float(re.search(r", ([\d.]+) s$", r.stdout.strip().splitlines()[-1]).group(1))
        onnx = export_checkpoint(ckpt, workdir / "walk_cmr.onnx").path
        got = check(str(onnx), None, 1)
        ok = all(f <= 1 and e <= 1.25 * teacher[1][t][1] for t, (f, e) in got.items())
        print(f"(d) {wall / 60:.1f} min of training, iteration {it}, {samples} samples: seed 1 {got} "
              f"{'PASS' if ok else 'not yet'}", flush=True)
        if ok:
            conf = check(str(onnx), None, 2)
            ok2 = all(f <= 1 and e <= 1.25 * teacher[2][t][1] for t, (f, e) in conf.items())
            print(f"(d) wall-clock to a walking CMR student ({label}): {wall / 60:.1f} min ({samples} samples); "
                  f"seed 2 {conf} (teacher {teacher[2]}) {'PASS' if ok2 else 'FAIL: training on'}")
            if ok2:
                return
    print(f"(d) no pass within {max_minutes} min of training ({label})")


def raw_ceiling(seconds: float, when: str) -> dict[str, float]:
    """(a) on every core: policy steps/s per terrain, summed over the cores, and printed with the mix."""
    cores = os.cpu_count() or 1
    per = {}
    with mp.get_context("spawn").Pool(cores) as pool:
        for terrain, diff in TERRAINS:
            per[terrain] = sum(pool.map(raw_physics, [(terrain, diff, seconds)] * cores))
            print(f"(a) raw physics {when}, {terrain}: {per[terrain]:.0f} policy steps/s on {cores} cores")
    mix = len(per) / sum(1.0 / v for v in per.values())  # half the steps on each terrain: the harmonic mean
    print(f"(a) raw physics {when}, cmr-train's mix (half flat, half uneven): {mix:.0f} policy steps/s", flush=True)
    return per


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=60)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--lcp", action="store_true", help="also measure cmr-train --method lcp")
    ap.add_argument("--collection-heavy", action="store_true", help="also measure --steps 24 --updates 2")
    ap.add_argument("--also", action="append", default=[], help="(c): also these cmr-train options (repeatable)")
    ap.add_argument("--walk-minutes", type=float, default=0.0, help="(d): at most this much training; 0 skips")
    ap.add_argument("--chunk-minutes", type=float, default=CHUNK_MIN, help="(d): training between checks")
    ap.add_argument("--walk-options", action="append", help="(d): cmr-train options of one run (repeatable)")
    ap.add_argument("--workdir", type=Path, help="(d): keep the students here (default: a temporary folder)")
    a = ap.parse_args()
    if not TEACHER.is_file():
        raise SystemExit(f"error: teacher not found: {TEACHER}")
    per = raw_ceiling(a.seconds, "before")
    coll = collection_alone(a.iterations)
    print(f"(b) collection, teacher acting, no learner: {coll:.0f} samples/s")
    e2e, coll_training, phys = throughput("cmr", a.iterations)
    print(f"(b) collection while training (median of cmr-train's collect_per_s): {coll_training:.0f} samples/s")
    print(f"(c) end-to-end, cmr: {e2e:.0f} samples/s over {a.iterations} iterations")
    if a.collection_heavy:  # more samples per update: the throughput end of the trade-off
        a.also.insert(0, "--steps 24 --updates 2")
    for opts in a.also:
        other, other_coll, _ = throughput("cmr", a.iterations, opts.split())
        print(f"(c) end-to-end, cmr {opts}: {other:.0f} samples/s (collection {other_coll:.0f})")
    if a.lcp:
        lcp, _, _ = throughput("lcp", a.iterations)
        print(f"(c) end-to-end, lcp: {lcp:.0f} samples/s (LCP / CMR throughput {lcp / e2e:.2f})")
    after = raw_ceiling(a.seconds, "after")  # the machine's speed drifts: the ceiling around (b) and (c)
    per = {t: (per[t] + after[t]) / 2 for t in per}
    raw = len(per) / sum(1.0 / v for v in per.values())
    print(f"(a) raw physics, the mean of before and after: flat {per['flat']:.0f}, mix {raw:.0f} policy steps/s")
    print(f"(c) the physics of the states that run visits (median physics_per_s): {phys:.0f} policy steps/s "
          f"({phys / raw:.2f} of the replay's); end-to-end / that: {e2e / phys:.3f}")
    if a.walk_minutes:
        teacher = {s: check(str(TEACHER), str(TEACHER_TOML), s) for s in (1, 2)}
        print(f"(d) teacher, seed 1: {teacher[1]}", flush=True)
        for k, opts in enumerate(a.walk_options or [""]):
            with tempfile.TemporaryDirectory() as tmp:
                work = a.workdir / f"walk{k}" if a.workdir else Path(tmp)
                work.mkdir(parents=True, exist_ok=True)
                walk(a.walk_minutes, work, opts.split(), a.chunk_minutes, teacher)
    print(f"ratios to the mix's raw physics: collection {coll / raw:.3f}, end-to-end {e2e / raw:.3f}; "
          f"to flat's: {coll / per['flat']:.3f}, {e2e / per['flat']:.3f}")
    print(f"end-to-end {e2e:.0f} samples/s; collection {coll:.0f} samples/s; raw physics {raw:.0f} steps/s; "
          f"ratio X/Z {e2e / raw:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
