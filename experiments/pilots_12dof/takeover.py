"""The 12-DOF students' falls on uneven ground, looked at step by step (run from the repository root).

A student checkpoint drives 16 G1s on uneven ground (difficulty 0.5, noise case I, random commands)
while unitree_rl_gym's LSTM teacher labels the same states (its state carried along the student's
trajectory, as DAgger's labels are made). Prints the per-step action MSE (student vs teacher) overall,
over the survivors, in the last 1 s before each fall and before that. With `takeover` the teacher
acts instead from the first step where that MSE exceeds THRESHOLD on: whether it recovers from the
states the student meets.

    python experiments/pilots_12dof/takeover.py CKPT SEED [student|takeover] [THRESHOLD]
"""

from __future__ import annotations

import sys

import numpy as np
import torch

from cmr_deploy.learn.nn.checkpoint import load_any
from cmr_deploy.learn.teacher import Teacher, teacher_contract
from cmr_deploy.policy.commands import CommandRanges, sample_schedule
from cmr_deploy.policy.observation import ObservationBuilder
from cmr_deploy.sim.env import G1Env
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.terrain import make_terrain

TEACHER = "checkpoints/stages/urg_teacher_g1_12dof.onnx"  # tools/reproduce/train_recipe_12dof.sh exports it
N, STEPS = 16, 1000


def student_step(model, x: torch.Tensor, h: torch.Tensor) -> tuple[np.ndarray, torch.Tensor]:
    """A student checkpoint's action for observations x (n, D), stepping its GRU state h (n, 1, H) when
    it has one."""
    with torch.no_grad():
        if model.cfg.memory:
            h = model.memory_step(x, h)
            return model.act_mean(x, h[:, 0])[0].numpy(), h
        out = model(x)
        return (out[0] if isinstance(out, tuple) else out).numpy(), h


def main() -> None:
    ckpt, seed = sys.argv[1], int(sys.argv[2])
    drive = sys.argv[3] if len(sys.argv) > 3 else "student"
    threshold = float(sys.argv[4]) if len(sys.argv) > 4 else 0.6
    model, student_c, _ = load_any(ckpt)
    teacher_c = teacher_contract(TEACHER, "")
    teacher = Teacher(TEACHER, teacher_c, N)
    env = G1Env(student_c, make_terrain("uneven", 0.5, seed), noise=NoiseConfig.from_case("I"), n=N)
    teacher_obs = ObservationBuilder(teacher_c, N)
    rng = np.random.default_rng(seed)
    rngs = [np.random.default_rng([seed, i]) for i in range(N)]
    cmds = np.stack([sample_schedule(rng, STEPS, 200, CommandRanges()) for _ in range(N)], 1)
    for i in range(N):
        env.reset(i)
        teacher_obs.reset(i)
    alive, took = np.ones(N, bool), np.zeros(N, bool)
    h = torch.zeros(N, 1, model.cfg.memory)
    errs = np.full((STEPS, N), np.nan)
    fall_t = np.full(N, -1)
    for t in range(STEPS):
        vals = env.sense(cmds[t])
        a_t = teacher(teacher_obs.build(vals))
        x = torch.from_numpy(env.obs_builder.build(env.perceive(vals, rngs)).astype(np.float32))
        a_s, h = student_step(model, x, h)
        errs[t] = np.where(alive, ((a_s - a_t) ** 2).mean(1), np.nan)
        if drive == "takeover":
            took |= alive & (errs[t] > threshold)
        env.step(np.where(took[:, None], a_t, a_s), active=alive)
        fell = env.fallen() & alive
        fall_t[fell] = t
        alive &= ~fell
    falls = np.flatnonzero(fall_t >= 0)
    pre = [errs[max(0, fall_t[i] - 50) : fall_t[i], i] for i in falls]
    early = [errs[: max(0, fall_t[i] - 100), i] for i in falls] + [errs[:, i] for i in np.flatnonzero(fall_t < 0)]
    survivors = np.nanmean(errs[:, fall_t < 0]) if (fall_t < 0).any() else float("nan")
    print(
        f"{ckpt} seed {seed} {drive}: falls {len(falls)}/{N}, taken over {int(took.sum())}; action MSE overall "
        f"{np.nanmean(errs):.4f}, survivors {survivors:.4f}, last 1 s before falls "
        f"{np.nanmean(np.concatenate(pre)) if pre else float('nan'):.4f}, before that "
        f"{np.nanmean(np.concatenate(early)):.4f}; falls at {sorted((fall_t[falls] / 50).round(2).tolist())} s"
    )


if __name__ == "__main__":
    main()
