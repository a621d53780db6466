"""The excitation run without DDS or a clock: `cmr-deploy --excite`'s frames, through the same safety layer,
into the emulator stepped in-process, logged as cmr-deploy logs a run (the same MCAP channels and
events; times on a simulated clock, one LowCmd and one LowState per 2 ms tick, each LowState logged
WIRE_S after the step it follows). Some ten times faster than the robot's minute: how `cmr-identify` is
checked against a known perturbation many times over (tests, tools/bench/bench_identify.py); the loopback
rehearsal over DDS (cmr-robot-sim --hang) is the same run with the real wire and scheduling.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP, stand_pose
from cmr_deploy.real.dds import wire
from cmr_deploy.real.emulator.config import EmulatorConfig
from cmr_deploy.real.emulator.robot import Emulator
from cmr_deploy.real.log.writer import RunLog
from cmr_deploy.real.runtime import excite, safety
from cmr_deploy.real.runtime.config import DeployConfig
from cmr_deploy.sim.perturb import Perturbation

WIRE_S = 0.0005  # s from the physics step to the LowState's receipt (loopback DDS, measured: well under 1 ms)


def draw_gap(rng: np.random.Generator) -> Perturbation:
    """A reality gap to identify, in the ranges cmr-identify is checked over (tests, tools/bench/bench_identify.py):
    latency 0-60 ms, kp and kd x 0.7-1.2, armature x 0.5-3, joint damping 0-1 N m s/rad, friction loss
    0-0.5 N m, attitude bias 0-0.05 rad."""
    return Perturbation(action_latency_ms=float(rng.uniform(0, 60)), kp_scale=float(rng.uniform(0.7, 1.2)),
                        kd_scale=float(rng.uniform(0.7, 1.2)), armature_scale=float(rng.uniform(0.5, 3.0)),
                        joint_damping=float(rng.uniform(0, 1.0)), joint_frictionloss=float(rng.uniform(0, 0.5)),
                        orientation_bias_rad=float(rng.uniform(0, 0.05)))


def excitation_log(path: str | Path, cfg: EmulatorConfig, groups: tuple[str, ...] = tuple(excite.GROUPS),
                   settle_s: float = 1.0) -> dict:
    """Run the excitation on the emulator `cfg` (hanging: cfg.hang_m > 0) and log it to `path`; the
    emulator's counts."""
    emu = Emulator(cfg)
    m = emu.env.model
    n = len(G1_MOTORS)
    kp, kd = np.array(HOLD_KP), np.array(HOLD_KD)
    d = DeployConfig(policy=None)  # cmr-deploy's defaults: --margin, --slew, the gains' bound
    lim = safety.Limits.from_model(m, d.margin, d.slew, d.kp_max_scale * kp, d.kp_max_scale * kd)
    ex = excite.for_model(m, lim.q_lo, lim.q_hi, groups)
    settle = int(round(settle_s / excite.TICK))  # the hold before the excitation: the stand pose at its gains
    log = RunLog(path, block=True)  # a simulated clock: every message, however fast it comes
    cmd = wire.new_cmd()
    cmd["mode_machine"] = cfg.mode_machine
    last_q, segment = np.array(stand_pose()), -1
    emu.data.qpos[emu.qadr] = last_q  # hanging at the stand pose (the ramp's end)
    mujoco.mj_forward(m, emu.data)
    try:
        for k in range(settle + ex.q.shape[0] + 1):
            t_ns = k * 2_000_000
            j = k - settle
            if j == 0:
                log.event(t_ns=t_ns, kind="state", previous="hold", state="excite", why="rehearsal")
            if j >= ex.q.shape[0]:
                log.event(t_ns=t_ns, kind="state", previous="excite", state="damping", why="excitation done")
                break
            if j >= 0 and (i := int(ex.segment[j])) != segment:
                segment, seg = i, ex.segments[i]
                log.event(t_ns=t_ns, kind="excite", group=seg.group, segment=seg.name, index=i)
            frame = ({"q": ex.q[j], "kp": ex.kp[j], "kd": ex.kd[j]} if j >= 0
                     else {"q": last_q, "kp": kp, "kd": kd})
            safe, _ = safety.limit({**frame, "dq": np.zeros(n), "tau": np.zeros(n)}, last_q, lim, excite.TICK)
            last_q = safe["q"]
            data = wire.CMD_LAYOUT.to_cdr(wire.set_motors(cmd, safe))
            log.lowcmd(data, t_ns)
            emu.accept(wire.CMD_LAYOUT.from_cdr(data))
            state = emu.step()
            log.lowstate(wire.STATE_LAYOUT.to_cdr(state), t_ns + int(WIRE_S * 1e9) + 2_000_000)
    finally:
        log.close()
    return dict(emu.counts)
