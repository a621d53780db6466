"""cmr-sim2sim on a motion-tracking policy (`evaluate.motion`): the clip played `--episodes` times from
`--seed` on one terrain, under one noise case (or none) and the reality-gap axes given (`--perturb`: pushes,
IMU biases, gains, latency), its metrics printed and, with --metrics-out, written as strict JSON. What a
clip's run does not do yet (several terrains or noise cases, a sweep, a campaign, recordings, the window,
the probe) is refused in one line, naming the option, before anything runs."""

from __future__ import annotations

from functools import partial

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import atomic_write_json
from cmr_deploy.evaluate.motion import ClipRun, play
from cmr_deploy.evaluate.provenance import versions
from cmr_deploy.policy.onnx import OnnxPolicy


def _refuse(o) -> None:
    """The first option given that a clip's run does not take, in one line."""
    given = [("a second --policy", len(o.policy_paths) > 1), ("a second --terrain", len(o.terrains) > 1),
             ("a second --difficulty", len(o.difficulties) > 1), ("a second --noise-case", len(o.noise_cases) > 1),
             ("--sweep", bool(o.sweeps)),
             ("--seeds", o.seeds > 1), ("--workers", o.workers > 1), ("--executor ray", o.executor == "ray"),
             ("--spawn", o.spawn), ("--connect", o.connect_addr is not None),
             ("--web", o.web_port is not None), ("--viewer with --rrd", o.viewer and o.rrd is not None),
             ("--replay", o.replay is not None),
             ("--probe", o.do_probe), ("--commands", o.mode != "random")]
    bad = next((name for name, on in given if on), None)
    if bad:
        raise CmrError(f"{bad}: not with a motion-tracking policy yet (its clip plays on one terrain under one noise "
                       "case; docs/motion.md)")


def _num(v, fmt: str) -> str:
    return "-" if v is None else format(v, fmt)


def _tracking(r: dict) -> str:
    """An episode's tracking figures in one line ("-" where it fell before the clip started)."""
    mp = r["mpjpe_m"]
    bodies = f", MPJPE {_num(mp['global'], '.3f')} m ({_num(mp['root_relative'], '.3f')} from the anchor)" if mp else ""
    return (f"joints {_num(r['joint_pos_error_rad'], '.3f')} rad off, anchor height "
            f"{_num(r['anchor_height_error_m']['max'], '.3f')} m off at most, drift "
            f"{_num(r['anchor_xy_error_m']['mean'], '.2f')} m, orientation "
            f"{_num(r['anchor_orientation_error_rad'], '.3f')} rad{bodies}")


def run_clip(o, policies: list[OnnxPolicy], seconds: float | None, cfg, echo) -> dict:
    """Play the one motion policy's clip on `cfg`'s terrain, noise and reality-gap axes (cmr-sim2sim's
    options, read and checked by run_sim2sim); print and write what it gives."""
    _refuse(o)
    pol, noise = policies[0], cfg.noise
    run = ClipRun(episodes=o.episodes, seed=o.seed, seconds=seconds, terrain=cfg.terrain,
                  difficulty=cfg.difficulty, noise=None if noise.exact else noise,
                  perturb=cfg.perturb, motion=o.motion, motion_fps=o.motion_fps)
    rec = None
    if o.rrd is not None:
        from cmr_deploy.evaluate.record import RerunRecorder

        rec = RerunRecorder(rrd=o.rrd)
    window = None
    if o.viewer:  # the episodes in MuJoCo's window, one after the other
        from cmr_deploy.evaluate.viewer_clip import watch

        window = partial(watch, pol, run, speed=o.speed, echo=echo)
    try:
        res = play(pol, run, robot=o.robot, recorder=rec, episodes=window)
    finally:
        if rec is not None:
            rec.close()
    s = res["summary"]
    c = pol.contract
    where = f"{run.terrain} (difficulty {run.difficulty:g}), noise {noise.label}"
    where += "".join(f", {k}={v:g}" for k, v in run.perturb.changed().items())
    echo(f"{where}")
    echo(f"{pol.path.name} ({pol.framework or 'its --contract'}): a motion clip of {res['clip_frames']} frames "
         f"({res['clip_frames'] * c.control_dt:.1f} s), {res['frames']} played after a {res['hold_s']:g} s hold at "
         f"its first frame; action scale: {res['action_scale_rule'] or 'the contract'}; rate: "
         f"{res['timing_rule'] or 'the contract'}")
    for r in res["episodes"]:
        end = "completed" if r["completed"] else f"{r['ended']} at frame {r['ended_at_frame']}"
        echo(f"episode {r['index']} (seed {r['seed']}): {end}; {_tracking(r)}")
    echo(f"success {s['success']} of {s['episodes']} (completed, anchor height within 0.25 m); completed "
         f"{s['completed']} of {s['episodes']}")
    out = {"kind": "motion", "policy": pol.path.name, "framework": pol.framework, **res, "versions": versions()}
    if o.metrics_out:
        atomic_write_json(o.metrics_out, out)
        echo(f"metrics written to {o.metrics_out}")
    if o.rrd is not None:
        echo(f"recording written to {o.rrd} (the robot, and its reference beside it, translucent)")
    return out
