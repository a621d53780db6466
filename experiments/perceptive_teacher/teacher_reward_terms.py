"""The blind teacher's reward terms under the PPO table (`rewards.REWARD_WEIGHTS`), per policy step.

    python experiments/perceptive_teacher/teacher_reward_terms.py [--steps 400]

Runs the perceptive actor as it starts (the blind teacher exactly: its map branch adds zeros) in
`finetune`'s own environment groups (8 G1s each, no proprioceptive noise): uneven ground at level 2
and stairs up at level 1, deterministic, then stairs up with the training's action noise (std 0.1).
Prints each weighted term's mean per step (dt x w_k x term_k) and the falls: whether the table
rewards what the teacher already does (a table that disagrees with its gait pulls PPO off it).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from cmr_deploy.learn.config import FinetuneConfig
from cmr_deploy.learn.finetune import build_policy
from cmr_deploy.learn.ppo_rollout import PPOGroup as _Group


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = FinetuneConfig(terrains=["uneven", "stairs_up"])
    policy, contract = build_policy(cfg)
    for index, level, std in ((0, 2, 0.0), (1, 1, 0.0), (1, 1, 0.1)):
        g = _Group(cfg, contract, index, 8, level)
        rng = np.random.default_rng(0)
        acc: dict[str, float] = {}
        for _ in range(args.steps):
            c = g.command()
            obs, _ = g.observe(c)
            with torch.no_grad():
                a = policy(torch.from_numpy(obs)).numpy()
            a = (a + std * rng.standard_normal(a.shape)).astype(np.float32)
            _, _, parts = g.step(a, c)
            for k, v in parts.items():
                acc[k] = acc.get(k, 0.0) + v / args.steps
        falls = sum(f for _, f in g.finished)
        print(f"{g.terrain_name} level {level}, action noise std {std}: reward per step {sum(acc.values()):.4f}, "
              f"{len(g.finished)} episodes ended, {falls} falls")
        print("   " + ", ".join(f"{k} {v:+.4f}" for k, v in sorted(acc.items(), key=lambda kv: kv[1])))


if __name__ == "__main__":
    main()
