"""How much memory does unitree_rl_gym's LSTM teacher need? (issue 29's diagnosis, not a test)

The 12-DOF students see a 6-frame history (0.12 s at 50 Hz); the teacher an LSTM state that can reach
back the whole episode. This runs the teacher with its LSTM state zeroed every K policy steps (so it
remembers at most K steps) on the acceptance setting, and prints falls and tracking per K: if the
teacher truncated to 6 steps falls where the full one does not, the students' history is too short to
copy it.

    python experiments/teacher_memory/teacher_memory.py [--seed 31] [--episodes 16] [--terrain uneven] \
        [--every 0 50 25 12 6]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TEACHER = ROOT / "checkpoints" / "stages" / "urg_teacher_g1_12dof.onnx"


class Forgetful:
    """An OnnxPolicy whose recurrent state is zeroed every `every` calls (0: never)."""

    def __init__(self, policy, every: int):
        self._p, self._every, self._calls = policy, every, 0

    def __getattr__(self, name):
        return getattr(self._p, name)

    def run(self):
        if self._every and self._calls and self._calls % self._every == 0:
            self._p.reset()
        self._calls += 1
        return self._p.run()


def one(job):
    every, seed, episodes, terrain = job
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.noise import NoiseConfig

    cfg = RunConfig(episodes=episodes, duration=20.0, seed=seed, terrain=terrain, noise=NoiseConfig.from_case("I"))
    res = evaluate(Forgetful(OnnxPolicy(TEACHER), every), cfg)
    falls = sum(1 for e in res["episodes"] if e["fall_rate"])
    return every, falls, res["summary"]["tracking_error_lin"]["mean"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=31)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--terrain", default="uneven")
    ap.add_argument("--every", type=int, nargs="+", default=[0, 50, 25, 12, 6])
    a = ap.parse_args()
    if not TEACHER.is_file():
        raise SystemExit(f"error: {TEACHER} not found: bash tools/reproduce/train_recipe_12dof.sh exports it")
    with ProcessPoolExecutor(2) as ex:
        rows = list(ex.map(one, [(k, a.seed, a.episodes, a.terrain) for k in a.every]))
    print(f"| LSTM state zeroed every | falls / {a.episodes} | tracking_error_lin (m/s) |\n|---|---|---|")
    for k, falls, tr in rows:
        print(f"| {'never' if k == 0 else f'{k} steps ({k * 0.02:.2f} s)'} | {falls} | {tr:.3f} |")


if __name__ == "__main__":
    main()
