"""What `cmr-identify` writes beside identified.json: the robot file with the fitted joint values applied
(usable as `cmr-sim2sim --robot`), the other values as `--perturb` options, and a report a person looks
at (logged against replayed joint angles before and after the fit, and the logged torque estimate
against the motors' law with the fitted values, per group)."""

from __future__ import annotations

import html
import os
from pathlib import Path

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.identification import identify
from cmr_deploy.real.log.logread import RunLogData
from cmr_deploy.real.runtime.excite import GROUPS, TICK

MODEL_AXES = ("joint_damping", "joint_frictionloss", "armature_scale")  # what the MJCF carries per joint
WIRE_AXES = ("action_latency_ms", "kp_scale", "kd_scale", "orientation_bias_rad", "gyro_bias_rad_s")


def check_log(log: RunLogData, mode_machine: int | None) -> None:
    """A whole log of a G1 29-DOF: its mode_machine a 29-DOF variant with nothing locked (core.g1_variants; or
    --mode-machine), its commands enabling the 29 motors and no others; one line otherwise."""
    from cmr_deploy.core.g1_variants import VARIANTS

    where = f"log {log.path.name}"
    if log.truncated:
        raise CmrError(f"{where}: truncated or corrupt (it ends inside a record: its writing stopped, as on a full "
                       "disk): an excitation to fit must be whole")
    found = sorted(set(log.states["mode_machine"].tolist()))
    full = {mm for mm, v in VARIANTS.items() if not v.unusable()}  # every motor there and free: the fit's model
    ok = full | ({mode_machine} if mode_machine is not None else set())
    if not set(found) <= ok:
        raise CmrError(f"{where}: mode_machine {found[-1] if found else '?'} is not a G1 29-DOF's "
                       f"({', '.join(map(str, sorted(ok)))}; --mode-machine N accepts another)")
    enabled = (log.cmds["mode"] == 1).any(axis=0)
    count = int(enabled.sum())
    if count != len(G1_MOTORS) or not enabled[: len(G1_MOTORS)].all():
        raise CmrError(f"{where}: its LowCmd frames enable {count} motors, a G1 29-DOF has {len(G1_MOTORS)}: a log "
                       "from a robot with another motor count")


def write_mjcf(robot: Path, fitted: dict[str, np.ndarray], out: Path) -> None:
    """The robot file with each group's fitted damping, friction loss and armature on its joints."""
    from cmr_deploy.sim.mjcf import _motor_constants, load_spec

    spec = load_spec(robot)
    joints = {j.name: j for j in spec.joints}
    constants = _motor_constants()
    for g, x in fitted.items():
        for name in GROUPS[g]:
            j = joints[name]
            arm = j.armature or constants.get(name, (0.0,))[0]  # where the file has none, as environments fill it
            damping = np.array(j.damping, float)  # MuJoCo 4: (linear, and higher-order terms)
            damping[0] += x[3]  # d' = d + d_add
            j.damping = damping
            j.frictionloss = j.frictionloss + x[4]
            j.armature = arm * x[5]
    if spec.meshdir or spec.texturedir:  # keep the file's assets where they are, relative to the output
        base = robot.resolve().parent
        for attr in ("meshdir", "texturedir"):
            d = getattr(spec, attr)
            if d:
                setattr(spec, attr, os.path.relpath((base / d).resolve(), out.parent.resolve()))
    try:
        xml = spec.to_xml()
    except Exception as e:
        raise CmrError(f"robot file {robot}: cannot be written back with the fitted values ({e})") from None
    out.write_text(xml)


def perturb_options(axes: dict[str, dict], model_too: bool) -> list[str]:
    """The identified values as cmr-sim2sim --perturb NAME=VALUE (the joint values too when model_too: for
    the project's model, where one value per axis stands for every joint)."""
    names = WIRE_AXES + (MODEL_AXES if model_too else ())
    return [f"{a}={axes[a]['value']:.4g}" for a in names if a in axes]


def report(replay: identify.FixedBaseReplay, wins: list[identify.GroupSpan], fitted: dict[str, np.ndarray],
           out: Path) -> list[str]:
    """One PNG per group (each joint's logged and replayed angle before and after the fit; the logged
    torque estimate against the motors' law with the fitted values) and report.html showing them; the
    files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    index = {n: i for i, n in enumerate(G1_MOTORS)}
    written = []
    for w in wins:
        motors = [index[j] for j in GROUPS[w.group]]
        segs = [(a, b, *replay.gains(a, b, "log")) for _, a, b in w.segments]
        x = fitted[w.group]
        before, after = replay.rollout(segs, [identify.per_motor({}), identify.per_motor({w.group: x})])
        t = np.concatenate(
            [a + TICK * (1 + np.arange(q.shape[0])) for (a, _, _, _), q in zip(segs, before, strict=True)]
        )
        qb, qa = np.concatenate(before), np.concatenate(after)
        qm, taum = replay.measured(t), replay.measured(t, "tau")
        # the motors' law on the logged state: tau = s_p kp (q_cmd(t - L) - q) - s_d kd dq
        s_k = np.clip(np.searchsorted(replay.tc, t - x[0] / 1000.0, side="right") - 1, 0, replay.tc.size - 1)
        qc = np.stack([np.interp(t - x[0] / 1000.0, replay.tc, replay.cq[:, j]) for j in motors], axis=1)
        dqm = np.stack([np.interp(t, replay.ts, replay.dq_meas[:, j]) for j in motors], axis=1)
        tau_law = x[1] * replay.ckp[s_k][:, motors] * (qc - qm[:, motors]) - x[2] * replay.ckd[s_k][:, motors] * dqm
        n = len(motors)
        fig, axes = plt.subplots(n, 2, figsize=(13, 1.6 * n + 1), sharex=True, squeeze=False)
        tt = t - t[0]
        for r, j in enumerate(motors):
            ax = axes[r, 0]
            ax.plot(tt, qm[:, j], "k", lw=1.2, label="logged")
            ax.plot(tt, qb[:, j], color="tab:red", lw=0.8, label="replay, nominal")
            ax.plot(tt, qa[:, j], color="tab:blue", lw=0.8, ls="--", label="replay, fitted")
            ax.set_ylabel(G1_MOTORS[j].replace("_joint", ""), fontsize=7)
            ax2 = axes[r, 1]
            ax2.plot(tt, taum[:, j], "k", lw=1.0, label="logged tau_est")
            ax2.plot(tt, tau_law[:, r], color="tab:blue", lw=0.8, ls="--", label="motors' law, fitted")
        axes[0, 0].set_title(f"{w.group}: joint angle (rad)")
        axes[0, 1].set_title("torque (N m)")
        axes[0, 0].legend(fontsize=6, loc="upper right")
        axes[0, 1].legend(fontsize=6, loc="upper right")
        axes[-1, 0].set_xlabel("s from the group's first segment")
        axes[-1, 1].set_xlabel("s")
        fig.tight_layout()
        name = f"fit_{w.group}.png"
        fig.savefig(out / name, dpi=80)
        plt.close(fig)
        written.append(name)
    return written


def html_page(summary: dict, figures: list[str]) -> str:
    """report.html: the values with their intervals, the residuals, the figures."""
    rows = "".join(
        f"<tr><td>{html.escape(a)}</td><td>{v['value']:.4g}</td><td>{v['low']:.4g} - {v['high']:.4g}</td><td>"
        + ", ".join(f"{g}: {gv['value']:.3g}" for g, gv in v.get("groups", {}).items())
        + "</td></tr>"
        for a, v in summary["axes"].items()
    )
    fit = summary["fit"]
    res = "".join(f"<tr><td>{html.escape(j)}</td><td>{fit['residual_before'][j] * 1000:.2f}</td>"
                  f"<td>{fit['residual_after'][j] * 1000:.2f}</td></tr>" for j in fit["residual_after"])
    notes = "".join(f"<li>{html.escape(n)}</li>" for n in summary["notes"])
    imgs = "".join(f'<h3>{html.escape(f)}</h3><img src="{html.escape(f)}" style="max-width:100%">' for f in figures)
    return (f"<!doctype html><meta charset=utf-8><title>cmr-identify {html.escape(summary['log'])}</title>"
            f"<h1>Identified reality gap: {html.escape(summary['log'])}</h1><ul>{notes}</ul>"
            "<h2>Values (95 % interval with the model error)</h2><table border=1 cellpadding=3>"
            f"<tr><th>--perturb axis</th><th>value</th><th>interval</th><th>per group</th></tr>{rows}</table>"
            "<h2>Residual per joint (mrad RMS): nominal replay, fitted replay</h2><table border=1 cellpadding=3>"
            f"<tr><th>joint</th><th>nominal</th><th>fitted</th></tr>{res}</table>{imgs}")
