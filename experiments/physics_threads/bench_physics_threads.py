"""Can one process step several G1s in parallel? Raw physics of N MjData sharing one MjModel, stepped
(4 substeps per policy step, open loop) by 1 or 2 Python threads (mj_step releases the GIL), against
one process per core. A measurement for the batched environment's design (the throughput issue).

    python experiments/physics_threads/bench_physics_threads.py [--envs 8] [--seconds 10]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _model():
    from cmr_deploy.core import contract
    from cmr_deploy.core.robot_file import TEACHER_CONTRACT
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    env = G1Env(contract.load_toml(TEACHER_CONTRACT), make_terrain("flat"))
    return env.model, env.data, env.decimation


def threaded(n_envs: int, n_threads: int, seconds: float) -> float:
    """Policy steps per second (summed over environments) in this process."""
    import mujoco

    m, d0, dec = _model()
    datas = [mujoco.MjData(m) for _ in range(n_envs)]
    for d in datas:
        d.qpos[:] = d0.qpos
        d.ctrl[:] = d0.ctrl
    groups = [datas[i::n_threads] for i in range(n_threads)]

    def work(group):
        for d in group:
            mujoco.mj_step(m, d, nstep=dec)

    steps, t0 = 0, time.perf_counter()
    with ThreadPoolExecutor(n_threads) as ex:
        while time.perf_counter() - t0 < seconds:
            for _ in range(20):
                if n_threads > 1:
                    list(ex.map(work, groups))
                else:
                    work(datas)
            steps += 20 * n_envs
            if steps % (2000 * n_envs) < 20 * n_envs:
                for d in datas:
                    d.qpos[:] = d0.qpos
                    d.qvel[:] = 0
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=10.0)
    a = ap.parse_args()
    one = threaded(a.envs, 1, a.seconds)
    two = threaded(a.envs, 2, a.seconds)
    with mp.get_context("spawn").Pool(2) as pool:
        procs = sum(pool.starmap(threaded, [(a.envs // 2, 1, a.seconds)] * 2))
    print(f"{a.envs} G1s, one process, 1 thread : {one:8.0f} policy steps/s")
    print(f"{a.envs} G1s, one process, 2 threads: {two:8.0f} policy steps/s ({two / one:.2f}x)")
    print(f"{a.envs} G1s, two processes        : {procs:8.0f} policy steps/s ({procs / one:.2f}x)")


if __name__ == "__main__":
    main()
