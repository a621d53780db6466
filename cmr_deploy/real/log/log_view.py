"""Any cmr-deploy log as a Rerun recording (`cmr-identify LOG --rrd OUT.rrd`): the G1 drawn from the logged
joint angles and IMU attitude (the pelvis at a fixed height: the log has no base position), each joint's
commanded against measured angle, the measured torque estimate, the commanded gains, and the state
machine's and the excitation's events on the timeline.

Entity paths (timeline `run_time`, s from the log's first LowState):
    robot/bodies/<body>[/<geom>]     Transform3D at RATE Hz (world frame: pelvis at PELVIS_Z, attitude
                                     from the IMU quaternion w, x, y, z, pelvis to world)
    joints/<joint>/{measured,commanded}   Scalars, rad
    torque/<joint>                   Scalars, N m (tau_est)
    gains/{kp,kd}                    Scalars, one series per motor (commanded)
    events                           TextLog: state changes, excitation segments, latches
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import AtomicOutput
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.evaluate.record import _xyzw, geom_archetype
from cmr_deploy.real.log.logread import RunLogData

RATE = 50.0  # Hz of the drawn robot and the plotted series (the log's 500 Hz would make a heavy file)
PELVIS_Z = 0.79  # m


def to_rrd(log: RunLogData, out: Path, robot: Path) -> Path:
    """Write the recording to `out` (a temporary name, renamed when complete)."""
    from cmr_deploy.sim.mjcf import load_spec

    spec = load_spec(robot)
    try:
        m = spec.compile()
    except Exception as e:
        raise CmrError(f"robot file {robot}: does not compile ({one_line(e)})") from None
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in G1_MOTORS]
    missing = [G1_MOTORS[i] for i, j in enumerate(jid) if j < 0]
    if missing:
        raise CmrError(f"robot file {robot}: no joint '{missing[0]}' for the log's motor of that name")
    free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    s = log.states
    t0 = float(s.t[0])
    t = np.arange(t0, float(s.t[-1]), 1.0 / RATE)
    q = np.stack([np.interp(t, s.t, s["q"][:, i]) for i in range(len(G1_MOTORS))], axis=1)
    k = np.clip(np.searchsorted(s.t, t), 0, s.t.size - 1)
    quat = s["quat"][k]
    d = mujoco.MjData(m)
    xpos, xquat = np.empty((t.size, m.nbody, 3)), np.empty((t.size, m.nbody, 4))
    for i in range(t.size):
        if free:
            a = m.jnt_qposadr[free[0]]
            d.qpos[a : a + 3] = (0.0, 0.0, PELVIS_Z)
            n = np.linalg.norm(quat[i])
            d.qpos[a + 3 : a + 7] = quat[i] / n if n > 0 else (1.0, 0.0, 0.0, 0.0)
        d.qpos[m.jnt_qposadr[jid]] = q[i]
        mujoco.mj_kinematics(m, d)
        xpos[i], xquat[i] = d.xpos, d.xquat
    with AtomicOutput(out) as tmp:  # renamed onto `out` once the footer is written
        _record(tmp, m, log, t, q, xpos, xquat)
    return out


def _record(tmp: Path, m, log: RunLogData, t: np.ndarray, q: np.ndarray, xpos: np.ndarray, xquat: np.ndarray):
    """The recording of the sampled poses and series, written to `tmp`."""
    s, c = log.states, log.cmds
    t0 = float(s.t[0])
    import rerun.blueprint as rrb

    rec = rr.RecordingStream("cmr-deploy-log")
    rec.save(str(tmp))
    rec.send_blueprint(rrb.Blueprint(rrb.Horizontal(
        rrb.Spatial3DView(origin="robot", name="G1 (logged angles and IMU)"),
        rrb.Vertical(rrb.TimeSeriesView(origin="joints", name="joint angle (rad): measured, commanded"),
                     rrb.TimeSeriesView(origin="torque", name="tau_est (N m)"),
                     rrb.TextLogView(origin="events", name="events")),
        column_shares=[2, 3])))
    idx = [rr.TimeColumn("run_time", duration=t - t0)]
    for g in range(m.ngeom):
        b = m.geom_bodyid[g]
        arch = geom_archetype(m, g) if b else None
        if arch is not None:
            path = f"robot/bodies/{m.body(b).name}/{m.geom(g).name or f'geom{g}'}"
            rec.log(path, rr.Transform3D(translation=m.geom_pos[g], quaternion=_xyzw(m.geom_quat[g])), static=True)
            rec.log(path, arch, static=True)
    for b in range(1, m.nbody):
        pose = rr.Transform3D.columns(translation=xpos[:, b], quaternion=_xyzw(xquat[:, b]))
        rec.send_columns(f"robot/bodies/{m.body(b).name}", indexes=idx, columns=pose)
    kc = np.clip(np.searchsorted(c.t, t, side="right") - 1, 0, c.t.size - 1)
    tau = np.stack([np.interp(t, s.t, s["tau"][:, i]) for i in range(len(G1_MOTORS))], axis=1)
    for i, name in enumerate(G1_MOTORS):
        j = name.removesuffix("_joint")
        rec.send_columns(f"joints/{j}/measured", indexes=idx, columns=rr.Scalars.columns(scalars=q[:, i]))
        cq = c["q"][kc, i]
        rec.send_columns(f"joints/{j}/commanded", indexes=idx, columns=rr.Scalars.columns(scalars=cq))
        rec.send_columns(f"torque/{j}", indexes=idx, columns=rr.Scalars.columns(scalars=tau[:, i]))
    for g in ("kp", "kd"):
        rec.log(f"gains/{g}", rr.SeriesLines(names=list(G1_MOTORS)), static=True)
        rec.send_columns(f"gains/{g}", indexes=idx, columns=rr.Scalars.columns(scalars=c[g][kc]))
    for e in log.events:
        rec.set_time("run_time", duration=max(e["t_ns"] / 1e9 - t0, 0.0))
        text = ", ".join(f"{a}={b}" for a, b in e.items() if a != "t_ns")
        rec.log("events", rr.TextLog(text, level=rr.TextLogLevel.WARN if e.get("state") == "damping" else "INFO"))
    rec.flush()
    rec.disconnect()  # finishes the file (its footer)
