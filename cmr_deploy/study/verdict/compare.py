"""Two verdicts compared check by check (`cmr-verdict --baseline`): what got worse or better.

Per check both ran: the verdict itself (pass -> fail is worse); the margin (worse when the whole edge
interval moved nearer nominal: the current grid's first failing level at or before the baseline's last
passing one); per level both ran, the fall rate (difference of proportions, 2 se) and tracking_error_lin
(episode by episode: the battery's k-th episode of a level is the same draw for every policy, so the
difference is paired, 2 se of the mean difference). The exit code rests on verdicts and margins (decided
by the sequential tests); the level-wise differences are their evidence, and with many levels an equal
policy shows a few by chance (said beside them).
"""

from __future__ import annotations

import math

import numpy as np

from cmr_deploy.study.regression import se_paired
from cmr_deploy.study.verdict.rule import FAIL, PASS

Z = 2.0
DECIDED = ("verdict", "margin")  # findings that rest on decided levels: the exit code's; level-wise ones are evidence


def _margin_change(cur: dict, base: dict) -> str | None:
    """worse / better when the two edge intervals on the check's grid do not overlap (None: they do)."""
    mc, mb = cur.get("margin"), base.get("margin")
    if not mc or not mb or cur.get("grid") != base.get("grid"):
        return None
    grid = cur["grid"]

    def rank(v, past: bool) -> int:  # a bound's place on the grid: -1 the nominal, len(grid) past it
        return (len(grid) if past else -1) if v is None else grid.index(v)

    if rank(mc["fails_from"], True) <= rank(mb["passes_to"], False):
        return "worse"
    if rank(mb["fails_from"], True) <= rank(mc["passes_to"], False):
        return "better"
    return None


def _rate_diff(a: dict, b: dict) -> tuple[float, float]:
    pa, pb = a["falls"] / a["episodes"], b["falls"] / b["episodes"]
    return pa - pb, math.sqrt(pa * (1 - pa) / a["episodes"] + pb * (1 - pb) / b["episodes"])


def _track_diff(a: dict, b: dict) -> tuple[float, float]:
    xa = {r["episode"]: r["tracking_error_lin"] for r in a["episode_rows"]}
    xb = {r["episode"]: r["tracking_error_lin"] for r in b["episode_rows"]}
    d = np.array([xa[k] - xb[k] for k in sorted(set(xa) & set(xb))], float)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return float("nan"), float("nan")
    return float(d.mean()), se_paired(d, np.zeros_like(d))


def _flag(diff: float, se: float) -> str | None:
    if not math.isfinite(diff) or diff == 0:
        return None
    if se == 0 or abs(diff) > Z * se:
        return "worse" if diff > 0 else "better"
    return None


def compare(current: dict, baseline: dict) -> list[dict]:
    """One row per finding: {check, what, change (worse | better), detail}."""
    base = {c["name"]: c for c in baseline["checks"]}
    out = []
    for c in current["checks"]:
        b = base.get(c["name"])
        if b is None:
            continue
        if {c["verdict"], b["verdict"]} == {PASS, FAIL}:
            out.append({"check": c["name"], "what": "verdict", "change": "worse" if c["verdict"] == FAIL else "better",
                        "detail": f"{b['verdict']} -> {c['verdict']}"})
        m = _margin_change(c, b)
        if m:
            out.append({"check": c["name"], "what": "margin", "change": m,
                        "detail": f"{_fmt_margin(b)} -> {_fmt_margin(c)}"})
        levels_b = {x["level"]: x for x in b["levels"]}
        for x in c["levels"]:
            y = levels_b.get(x["level"])
            if y is None:
                continue
            for what, (d, se) in (("falls", _rate_diff(x, y)), ("tracking_error_lin", _track_diff(x, y))):
                f = _flag(d, se)
                if f:
                    out.append({"check": c["name"], "what": f"{what} at {x['level']}", "change": f,
                                "detail": f"{d:+.3g} (se {se:.2g})"})
    return out


def level_comparisons(current: dict, baseline: dict) -> int:
    """How many level-wise comparisons were made (two metrics per level both ran): equal but different
    policies flag about 1 in 40 of them as worse by chance (one-sided, 2 se)."""
    base = {c["name"]: {x["level"] for x in c["levels"]} for c in baseline["checks"]}
    return 2 * sum(len({x["level"] for x in c["levels"]} & base.get(c["name"], set())) for c in current["checks"])


def margin_words(c: dict) -> str:
    """A check's margin as its grid shows it: the last level shown to pass and the first one that did not,
    with the levels left not decided; never a pass that no level showed."""
    m, grid = c["margin"], c["grid"]
    lo, hi = m["passes_to"], m["fails_from"]
    opened = m["open_levels"]
    note = f" (not decided at {', '.join(f'{v:g}' for v in opened)})" if opened else ""
    if lo is None and hi is not None and hi == grid[0]:
        words = f"fails from {hi:g}, the grid's first level" if opened else f"fails at every level tried, from {hi:g}"
    elif lo is None:
        words = "no level decided" if hi is None else f"no level shown to pass, fails from {hi:g}"
    elif hi is None:
        words = f"passes to {lo:g}, not decided past it"
        if lo == grid[-1]:
            words = f"passes at every level of the grid, to {lo:g}"
    else:
        words = f"passes to {lo:g}, fails from {hi:g}"
    return words + note


def _fmt_margin(c: dict) -> str:
    return margin_words(c)
