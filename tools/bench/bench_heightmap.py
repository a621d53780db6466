"""Benchmark: one 15 x 15 height-map sample (scan of the terrain, then noise case I) per terrain.

python tools/bench/bench_heightmap.py [--samples 5000]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from cmr_deploy.sim.noise import NoiseConfig, ObservationNoise
from cmr_deploy.sim.sensors import BaseState, HeightScanner
from cmr_deploy.sim.terrain import TERRAINS, make_terrain


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=5000)
    args = ap.parse_args()
    scanner = HeightScanner(15, 15, 0.1)
    noise = ObservationNoise(NoiseConfig.from_case("I"))
    rng = np.random.default_rng(0)
    poses = rng.uniform(-3, 3, (args.samples, 3))
    print(f"{'terrain':<16} {'scan us':>8} {'scan+noise us':>14}   (target <= 100 us per sample)")
    for name in TERRAINS:
        t = make_terrain(name, 0.5, 0)
        bases = []
        for x, y, yaw in poses:
            c, s = math.cos(yaw), math.sin(yaw)
            rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
            bases.append(BaseState(np.array([x, y, 0.8]), rot, np.zeros(3), np.zeros(3)))
        t0 = time.perf_counter()
        for b in bases:
            scanner.scan(t, b)
        t1 = time.perf_counter()
        for b in bases:
            noise.heights(scanner.scan(t, b), rng)
        t2 = time.perf_counter()
        us = 1e6 / args.samples
        print(f"{name:<16} {(t1 - t0) * us:8.1f} {(t2 - t1) * us:14.1f}")


if __name__ == "__main__":
    main()
