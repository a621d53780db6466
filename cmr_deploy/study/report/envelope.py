"""The reality-gap envelope: per perturbation axis and policy, falls, success and tracking against the
level (`envelope_<axis>.png`), and the margins table (`envelope.md`): the largest level at which a
policy keeps falls <= 1 in 16 and tracking within 1.25x of its own unperturbed figure.

Runs come from `cmr-sim2sim --sweep AXIS=...` campaigns: a run's `perturb` names the one axis away from
neutral (none: the unperturbed level). Error bars: 95 % Wilson intervals for rates, two standard errors
of the mean for tracking. Levels are compared on the same robot model, terrain, noise case and command
mode.

The robot model is an axis of its own (`robot_models.md`): a policy's unperturbed runs on two models
(cmr-sim2sim --robot), side by side, each difference from the project's model marked where it holds at
two standard errors.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cmr_deploy.core.fileio import atomic_write_text
from cmr_deploy.sim.perturb import Perturbation
from cmr_deploy.study.report.stats import difference, wilson
from cmr_deploy.study.report.tables import method_of

FALLS_OK = 1 / 16  # at most 1 fall in 16 episodes
TRACK_OK = 1.25  # tracking within 1.25x of the unperturbed run
NEUTRAL = {f: getattr(Perturbation(), f) for f in Perturbation.__dataclass_fields__}
# where an axis's neutral value is a sentinel, the physical value it stands for (to order levels by how far
# they go): foot_friction 0 = the model's own sliding friction, 1.0 for both G1 models here
EFFECTIVE_NEUTRAL = {"foot_friction": 1.0}
BASELINES = ("HIM", "LCP", "Naive PPO")  # the students CMR is compared with


def policy_label(policy: str, setting: tuple) -> str:
    """A policy in a figure, unambiguously: method, its name (which carries its DOF), terrain, noise, model."""
    model = "" if setting[4] == "project" else f", {setting[4]}"
    return f"{method_of(policy)} ({policy}), {setting[0]}, noise {setting[2]}{model}"


def _setting(r: dict) -> tuple:
    return (r["terrain"], r["difficulty"], r["noise"], r["commands"], r.get("robot", "project"))


def levels(runs: list[dict]) -> dict[str, dict[tuple, list[tuple[float, dict]]]]:
    """axis -> (policy, setting) -> [(level, run)] sorted by level, the unperturbed run at the neutral level."""
    out: dict[str, dict[tuple, list]] = {}
    base = {(r["policy"], _setting(r)): r for r in runs if not r.get("perturb")}
    for r in runs:
        p = r.get("perturb") or {}
        if len(p) != 1:
            continue
        (axis, value), key = next(iter(p.items())), (r["policy"], _setting(r))
        group = out.setdefault(axis, {}).setdefault(key, [])
        group.append((float(value), r))
        if key in base and not any(v == NEUTRAL[axis] for v, _ in group):
            group.append((float(NEUTRAL[axis]), base[key]))
    for axis in out:
        for key in out[axis]:
            out[axis][key].sort(key=lambda x: x[0])
    return out


def _stats(run: dict) -> dict:
    eps = run["episodes"]
    n = len(eps)
    k = sum(1 for e in eps if e["fall_rate"])
    tr = np.array([e["tracking_error_lin"] for e in eps], float)
    succ = sum(1 for e in eps if e.get("success", 0) >= 0.5)
    se = float(np.nanstd(tr, ddof=1) / math.sqrt(n)) if n > 1 else 0.0
    pw = np.array([e["joint_power"] for e in eps], float)
    return {"n": n, "falls": k, "fall_ci": wilson(k, n), "success": succ / n, "success_ci": wilson(succ, n),
            "track": float(np.nanmean(tr)), "track_se": se, "power": float(np.nanmean(pw)),
            "power_se": float(np.nanstd(pw, ddof=1) / math.sqrt(n)) if n > 1 else 0.0}


def margin(points: list[tuple[float, dict]], axis: str) -> tuple[float | None, float | None] | None:
    """(lowest, highest) level reached walking away from neutral on each side while every level keeps
    falls <= 1/16 and tracking <= 1.25x the unperturbed (None for a side not swept); None when the
    unperturbed run is missing or itself fails."""
    neutral = NEUTRAL[axis]
    base = next((r for v, r in points if v == neutral), None)
    if base is None:
        return None
    ref = _stats(base)
    if ref["falls"] / ref["n"] > FALLS_OK:
        return None
    centre = EFFECTIVE_NEUTRAL.get(axis, neutral)

    def ok(r: dict) -> bool:
        s = _stats(r)
        return s["falls"] / s["n"] <= FALLS_OK and s["track"] <= TRACK_OK * ref["track"]

    sides = []
    for below in (True, False):
        side = sorted(((v, r) for v, r in points if v != neutral and (v < centre) == below),
                      key=lambda x: abs(x[0] - centre))
        if not side:
            sides.append(None)
            continue
        reached = neutral
        for v, r in side:
            if not ok(r):
                break
            reached = v
        sides.append(reached)
    return sides[0], sides[1]


def _cell(m, axis: str) -> str:
    if m is None:
        return "fails unperturbed"
    neutral = NEUTRAL[axis]
    lo, hi = m
    parts = [f"{v:g}" if v != neutral else "none" for v in (lo, hi) if v is not None]
    return " / ".join(parts) if len(parts) > 1 else parts[0]


def margins_table(env: dict) -> str:
    lines = ["| policy | setting | " + " | ".join(sorted(env)) + " |", "|---|---|" + "---|" * len(env)]
    keys = sorted({k for axis in env.values() for k in axis})
    for policy, setting in keys:
        cells = []
        for axis in sorted(env):
            pts = env[axis].get((policy, setting))
            cells.append("-" if pts is None else _cell(margin(pts, axis), axis))
        name = f"{method_of(policy)} ({policy})"
        model = "" if setting[4] == "project" else f", {setting[4]}"
        where = f"{setting[0]} d{setting[1]:g}, noise {setting[2]}{model}"
        lines.append(f"| {name} | {where} | " + " | ".join(cells) + " |")
    ns = sorted({len(r["episodes"]) for axis in env.values() for pts in axis.values() for _, r in pts})
    runs = " or ".join(f"{math.floor(n * FALLS_OK)} of {n}" for n in ns)
    few = [n for n in ns if n < round(1 / FALLS_OK)]
    caveat = (f" With {' or '.join(map(str, few))} episodes a level cannot show a fall rate <= 1 in 16 (a 95 % "
              "interval at 0 falls reaches well above it): these margins are where no fall was seen, not a "
              "rate.") if few else ""
    head = (f"The farthest level of each axis (each side of neutral, low / high, where swept both ways) at which "
            f"falls <= 1 in 16 of the episodes run (here: at most {runs}) and tracking_error_lin <= {TRACK_OK}x "
            "the policy's unperturbed run, every level between it and neutral passing too; none: not even the "
            f"first level swept passes. foot_friction 0 is the model's own coefficient (1.0).{caveat}\n\n")
    return head + "\n".join(lines) + "\n"


def method_differences(env: dict) -> str:
    """Markdown: CMR against each other student of its family (the same name after the method, e.g.
    g1_29dof) at every level both ran (the unperturbed level once), fall rate and tracking_error_lin
    from per-episode values: per pair and metric, the levels where CMR is better or worse by more than
    two standard errors, and how many comparisons were made."""
    runs: dict[tuple, dict[str, dict]] = {}  # (policy, setting) -> level name -> run, the unperturbed one once
    for axis, groups in sorted(env.items()):
        for key, pts in sorted(groups.items()):
            for level, run in pts:
                name = "unperturbed" if level == NEUTRAL[axis] else f"{axis} {level:g}"
                runs.setdefault(key, {}).setdefault(name, run)
    pairs = [(p, o, mine, theirs) for (p, setting), mine in sorted(runs.items())
             if method_of(p) == "CMR" and "_" in p
             for (o, s2), theirs in sorted(runs.items())
             if s2 == setting and o.split("_", 1)[-1] == p.split("_", 1)[1] and method_of(o) in BASELINES]
    rows, total, held = [], 0, 0
    for policy, other, mine, theirs in pairs:
        for metric in ("fall_rate", "tracking_error_lin"):
            n, verdicts = 0, {"better": [], "worse": []}
            for name in (lv for lv in mine if lv in theirs):
                d, se = difference([e[metric] for e in mine[name]["episodes"]],
                                   [e[metric] for e in theirs[name]["episodes"]])
                if not np.isfinite(se):
                    continue
                n += 1
                if abs(d) > 2 * se:
                    verdicts["better" if d < 0 else "worse"].append(name)
            total, held = total + n, held + len(verdicts["better"]) + len(verdicts["worse"])
            rows.append(f"| {policy} - {other} | {metric} | {n} | {', '.join(verdicts['better']) or '-'} | "
                        f"{', '.join(verdicts['worse']) or '-'} |")
    if total == 0:  # no CMR beside another student of its family (a user's own policy): no section
        return ""
    lines = [f"## CMR against the other students, level by level\n\n{total} comparisons (fall rate and "
             f"tracking_error_lin at every level both policies ran); {held} differ by more than two standard "
             "errors. Equal policies would differ so in about 1 comparison in 20 by chance.\n",
             "| CMR - other | metric | comparisons | CMR better at | CMR worse at |",
             "|---|---|---|---|---|"]
    return "\n".join(lines + rows) + "\n"


def _differs(a: dict, b: dict, metric: str) -> str:
    """mean(b) - mean(a) over two runs' episodes, with * where it exceeds two standard errors of the difference."""
    d, se = difference([e[metric] for e in b["episodes"]], [e[metric] for e in a["episodes"]])
    return f"{d:+.3f}" + (" *" if abs(d) > 2 * se else "")


def robot_models_table(runs: list[dict]) -> str | None:
    """Each policy's unperturbed runs on each robot model, side by side (None: no policy ran on two)."""
    groups: dict[tuple, dict[str, dict]] = {}
    for r in runs:
        if not r.get("perturb"):
            groups.setdefault((r["policy"], _setting(r)[:4]), {})[r.get("robot", "project")] = r
    rows = []
    for (policy, setting), by_model in sorted(groups.items()):
        if len(by_model) < 2:
            continue
        ref = by_model.get("project")
        for model in sorted(by_model, key=lambda m: (m != "project", m)):
            s = _stats(by_model[model])
            diff = (
                ("", "")
                if ref is None or model == "project"
                else (
                    _differs(ref, by_model[model], "tracking_error_lin"),
                    _differs(ref, by_model[model], "joint_power"),
                )
            )
            rows.append(f"| {method_of(policy)} ({policy}) | {setting[0]} d{setting[1]:g}, noise {setting[2]} | "
                        f"{model} | {s['falls']}/{s['n']} | {s['track']:.3f} +- {2 * s['track_se']:.3f} | {diff[0]} | "
                        f"{s['power']:.1f} +- {2 * s['power_se']:.1f} | {diff[1]} |")
    if not rows:
        return None
    head = ("# The robot model as an axis\n\nEach policy's unperturbed runs on each model (the same seed, so the "
            "same terrains and commands), +- two standard errors of the mean; the difference from the project's "
            "model, * where it exceeds two standard errors of the difference. `python "
            "tools/reproduce/compare_models.py --robot FILE` lists what differs between the models (masses, "
            "armature, friction, collision geometry).\n\n| policy | setting | model | falls | tracking_error_lin (m/s) "
            "| vs project | joint_power (W) | vs project |\n|---|---|---|---|---|---|---|---|\n")
    return head + "\n".join(rows) + "\n"


def envelope_outputs(runs: list[dict], out: Path) -> list[Path]:
    written = []
    models = robot_models_table(runs)
    if models is not None:
        p = out / "robot_models.md"
        atomic_write_text(p, models)
        written.append(p)
    env = levels(runs)
    if not env:
        return written
    from cmr_deploy.study.report.figures import _plt, _save

    plt = _plt()
    for axis, groups in sorted(env.items()):
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
        colours = plt.get_cmap("tab20" if len(groups) > 10 else "tab10")
        for k, ((policy, setting), pts) in enumerate(sorted(groups.items())):
            x = [v for v, _ in pts]
            st = [_stats(r) for _, r in pts]
            fr = np.array([s["falls"] / s["n"] for s in st])
            lo = np.array([s["fall_ci"][0] for s in st])
            hi = np.array([s["fall_ci"][1] for s in st])
            label = policy_label(policy, setting)
            c = colours(k % colours.N)
            a1.errorbar(x, fr, yerr=[fr - lo, hi - fr], marker="o", capsize=3, label=label, color=c)
            tr = np.array([s["track"] for s in st])
            a2.errorbar(x, tr, yerr=2 * np.array([s["track_se"] for s in st]), marker="o", capsize=3, label=label,
                        color=c)
        a1.axhline(FALLS_OK, color="grey", lw=0.8, ls="--")
        a1.set(xlabel=axis, ylabel="fall rate (95 % Wilson)", ylim=(-0.02, 1.02))
        a2.set(xlabel=axis, ylabel="tracking_error_lin m/s (2 se)")
        a1.legend(fontsize=7)
        written.append(_save(fig, out / f"envelope_{axis}.png"))
    p = out / "envelope.md"
    text = "# The reality-gap envelope\n\n" + margins_table(env) + "\n" + method_differences(env)
    atomic_write_text(p, text)
    written.append(p)
    return written
