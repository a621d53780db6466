"""The reality-gap envelope: per perturbation axis and policy, falls, success and tracking against the
level (`envelope_<axis>.png`), and the margins table (`envelope.md`): the largest level at which a
policy keeps falls <= 1 in 16 and tracking within 1.25x of its own unperturbed figure.

Runs come from `cmr-sim2sim --sweep AXIS=...` campaigns: a run's `perturb` names the one axis away from
neutral (none: the unperturbed level). Error bars: 95 % Wilson intervals for rates, two standard errors
of the mean for tracking. Levels are compared on the same terrain, noise case and command mode.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from cmr_deploy.core.fileio import atomic_write_bytes
from cmr_deploy.sim.perturb import Perturbation
from cmr_deploy.study.report.stats import wilson
from cmr_deploy.study.report.tables import method_of

FALLS_OK = 1 / 16  # at most 1 fall in 16 episodes
TRACK_OK = 1.25  # tracking within 1.25x of the unperturbed run
NEUTRAL = {f: getattr(Perturbation(), f) for f in Perturbation.__dataclass_fields__}
# where an axis's neutral value is a sentinel, the physical value it stands for (to order levels by how far
# they go): foot_friction 0 = the model's own sliding friction, 1.0 for both G1 models here
EFFECTIVE_NEUTRAL = {"foot_friction": 1.0}


def _setting(r: dict) -> tuple:
    return (r["terrain"], r["difficulty"], r["noise"], r["commands"])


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
    return {"n": n, "falls": k, "fall_ci": wilson(k, n), "success": succ / n, "success_ci": wilson(succ, n),
            "track": float(np.nanmean(tr)), "track_se": se}  # fmt: skip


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
                      key=lambda x: abs(x[0] - centre))  # fmt: skip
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
        lines.append(f"| {name} | {setting[0]} d{setting[1]:g}, noise {setting[2]} | " + " | ".join(cells) + " |")
    head = (f"The farthest level of each axis (each side of neutral, low / high, where swept both ways) at which "
            f"falls <= 1 in 16 and tracking_error_lin <= {TRACK_OK}x the policy's unperturbed run, every level "
            "between it and neutral passing too; none: not even the first level swept passes. foot_friction "
            "0 is the model's own coefficient (1.0).\n\n")  # fmt: skip
    return head + "\n".join(lines) + "\n"


def envelope_outputs(runs: list[dict], out: Path) -> list[Path]:
    env = levels(runs)
    if not env:
        return []
    from cmr_deploy.study.report.figures import _plt, _save

    plt = _plt()
    written = []
    for axis, groups in sorted(env.items()):
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
        for (policy, setting), pts in sorted(groups.items()):
            x = [v for v, _ in pts]
            st = [_stats(r) for _, r in pts]
            fr = np.array([s["falls"] / s["n"] for s in st])
            lo = np.array([s["fall_ci"][0] for s in st])
            hi = np.array([s["fall_ci"][1] for s in st])
            label = f"{method_of(policy)} {setting[0]}"
            a1.errorbar(x, fr, yerr=[fr - lo, hi - fr], marker="o", capsize=3, label=label)
            tr = np.array([s["track"] for s in st])
            a2.errorbar(x, tr, yerr=2 * np.array([s["track_se"] for s in st]), marker="o", capsize=3, label=label)
        a1.axhline(FALLS_OK, color="grey", lw=0.8, ls="--")
        a1.set(xlabel=axis, ylabel="fall rate (95 % Wilson)", ylim=(-0.02, 1.02))
        a2.set(xlabel=axis, ylabel="tracking_error_lin m/s (2 se)")
        a1.legend(fontsize=7)
        written.append(_save(fig, out / f"envelope_{axis}.png"))
    p = out / "envelope.md"
    atomic_write_bytes(p, ("# The reality-gap envelope\n\n" + margins_table(env)).encode())
    written.append(p)
    return written
