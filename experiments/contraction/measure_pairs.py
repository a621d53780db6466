"""S_t+1 / S_t on the Lipschitz term's training pairs (issue #62), both constructions, for one checkpoint.

The student drives its own rollouts (beta 0, DAgger's later stages) in the training environments of its last
stage; the chunks go into the trainer's own buffer, and pairs are drawn as the trainer draws them. For each
pair S_t = ||phi(s_t) - phi(s'_t)||^2 and S_t+1 with s'_t+1 either the twin's next observation (a fresh draw:
"twin", how the shipped students were trained) or s'_t's own successor ("carried", the default since #62).

    python experiments/contraction/measure_pairs.py CHECKPOINT [--dof 29|12] [--rollouts 24] [--seed 7] [--out J]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
import torch

from cmr_deploy.learn.config import TrainConfig
from cmr_deploy.learn.distill import method_terms, successor_twin
from cmr_deploy.learn.distill_rollout import Collector
from cmr_deploy.learn.nn import checkpoint
from cmr_deploy.learn.nn.losses import sq_distance
from cmr_deploy.learn.storage import ChunkBuffer, Minibatch

TEACHER12 = "checkpoints/stages/urg_teacher_g1_12dof.onnx"  # experiments/contraction/pilot.sh makes it


def stage_config(dof: int, seed: int) -> TrainConfig:
    """The last stage's training environments (train_stand.sh's late29 / late12), learner-local only."""
    common = dict(envs=16, workers=0, learner_envs=16, seed=seed, beta_zero=0.0, train_alpha_proprio_max=2.0,
                  terrains=["flat", "uneven", "uneven", "uneven"], group=4, stand_share=0.3)
    if dof == 12:
        return TrainConfig(teacher=TEACHER12, teacher_contract="", max_difficulty=0.7,
                           perturb={"push_mps": 0.8, "push_interval_s": 2.0},
                           train_noise_terms=("base_ang_vel",), **common)
    return TrainConfig(max_difficulty=0.9, **common)


def summary(s_t: np.ndarray, s_next: np.ndarray, kappa: float) -> dict:
    r = s_next / np.maximum(s_t, 1e-12)
    return {
        "violation_rate": float(np.mean(s_next > kappa**2 * s_t)),
        "ratio_mean": float(r.mean()),
        "ratio_median": float(np.median(r)),
        "ratio_of_means": float(s_next.mean() / s_t.mean()),
        "per_step_decay_median": float(np.sqrt(np.median(r))),  # ||d_t+1|| / ||d_t||
        "term_unweighted": float(np.maximum(s_next - kappa**2 * s_t, 0.0).mean()),
        "S_t_mean": float(s_t.mean()),
    }


def measure(path: str, dof: int, rollouts: int, seed: int, pairs: int = 4096) -> dict:
    model, _ = checkpoint.load_project(checkpoint.read(path), path)
    cfg = stage_config(dof, seed)
    col = Collector(cfg, [(k, 4) for k in range(4)], model)
    buf = ChunkBuffer(rollouts, cfg.steps, col.E, col.D, col.A)
    for _ in range(rollouts):
        buf.add(col.rollout(0.0))
    mb = Minibatch([pairs], col.D, col.A)
    b = mb.fill([buf], np.random.default_rng(seed))
    hist = model.cfg.encoder_in[0]
    out = {"checkpoint": path, "dof": dof, "seed": seed, "pairs": pairs, "samples": rollouts * cfg.steps * col.E}
    with torch.no_grad():
        z, z2, zn = model.encode(b["s"]), model.encode(b["s2"]), model.encode(b["s_next"])
        s_t = sq_distance(z, z2).numpy()
        spread2 = float(sq_distance(z, z.mean(0)).mean())  # the latent's mean square spread over the states
        out["latent_spread"] = spread2**0.5
        out["S_t_over_spread2"] = float(s_t.mean() / spread2)  # the noise's share of the latent, scale-free
        for name, s2n in (("twin", b["s2_next"]), ("carried", successor_twin(b["s_next"], b["s2"], hist, cfg.history))):
            out[name] = summary(s_t, sq_distance(zn, model.encode(s2n)).numpy(), cfg.kappa)
            logged = method_terms(model, b, replace(cfg, contraction_pairs=name))  # what the trainer logs
            out[name]["logged"] = {k: float(v) for k, v in logged.items() if k.startswith("contraction")}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("--dof", type=int, default=29)
    ap.add_argument("--rollouts", type=int, default=24)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out")
    a = ap.parse_args()
    torch.set_num_threads(1)
    res = measure(a.checkpoint, a.dof, a.rollouts, a.seed)
    text = json.dumps(res, indent=1)
    print(text)
    if a.out:
        with open(a.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
