"""Swing-foot clearance of the teacher and a 12-DOF student on flat ground (run from the repository root):
4 G1s walking forward at 0.5 m/s for 10 s, no noise; the ankle-roll links' highest point in each 0.8 s
gait cycle (after the first 2 s), against their lowest.

    python experiments/pilots_12dof/foot_clearance.py CKPT
"""

from __future__ import annotations

import sys

import mujoco
import numpy as np
import torch
from takeover import student_step  # beside this script

from cmr_deploy.learn.nn.checkpoint import load_any
from cmr_deploy.learn.teacher import Teacher, teacher_contract
from cmr_deploy.policy.observation import ObservationBuilder
from cmr_deploy.sim.env import G1Env
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.sim.terrain import make_terrain

TEACHER = "checkpoints/stages/urg_teacher_g1_12dof.onnx"
N = 4
FEET = ("left_ankle_roll_link", "right_ankle_roll_link")


def main() -> None:
    model, student_c, _ = load_any(sys.argv[1])
    teacher_c = teacher_contract(TEACHER, "")
    for who in ("teacher", "student"):
        teacher = Teacher(TEACHER, teacher_c, N)
        env = G1Env(student_c, make_terrain("flat", 0.0, 0), noise=NoiseConfig(), n=N)
        teacher_obs = ObservationBuilder(teacher_c, N)
        for i in range(N):
            env.reset(i)
            teacher_obs.reset(i)
        feet = [mujoco.mj_name2id(env.model, mujoco.mjtObj.mjOBJ_BODY, b) for b in FEET]
        cmd = np.tile([0.5, 0.0, 0.0], (N, 1))
        h = torch.zeros(N, 1, model.cfg.memory)
        z = []
        for _ in range(500):
            vals = env.sense(cmd)
            a_t = teacher(teacher_obs.build(vals))
            x = torch.from_numpy(env.obs_builder.build(env.perceive(vals, None)).astype(np.float32))
            a_s, h = student_step(model, x, h)
            env.step(a_t if who == "teacher" else a_s)
            z.append([[d.xpos[b][2] for b in feet] for d in env.datas])
        z = np.array(z)[100:]  # (step, robot, foot), m
        peaks = z[: len(z) // 40 * 40].reshape(-1, 40, N, 2).max(1)  # per 0.8 s cycle
        lift = peaks.mean() - z.min()
        print(f"{who}: swing peak {peaks.mean():.3f} m, {lift:.3f} m above the lowest; falls {env.fallen().sum()}")


if __name__ == "__main__":
    main()
