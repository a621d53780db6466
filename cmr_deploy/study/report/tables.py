"""The report's markdown tables: metrics per method (best in bold), forward terrain levels and success,
and the significance of CMR's differences to each baseline."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_deploy.core.fileio import atomic_write_text
from cmr_deploy.evaluate.results import falls
from cmr_deploy.study.report.stats import difference

SEVEN = ("joint_power", "action_rate", "action_smoothness", "dof_vel", "dof_acc", "distance", "tracking_error")


SIM2SIM = ("tracking_error", "dof_vel", "action_rate", "joint_power")


HIGHER_IS_BETTER = {"distance"}


LABELS = {
    "tracking_error": "Command Tracking Error",
    "tracking_error_lin": "Tracking Error (lin)",
    "joint_power": "Joint Power",
    "action_rate": "Action Rate",
    "action_smoothness": "Action Smoothness",
    "dof_vel": "DoF Vel",
    "dof_acc": "DoF Acc",
    "distance": "Distance",
    "fall_rate": "Fall Rate",
}


METHOD_NAMES = {"cmr": "CMR", "him": "HIM", "lcp": "LCP", "naive": "Naive PPO", "teacher": "Teacher", "ppo": "Teacher"}


ORDER = ("CMR", "HIM", "LCP", "Naive PPO", "Teacher")


def method_of(policy: str) -> str:
    head = policy.split("_")[0].lower()
    return METHOD_NAMES.get(head, policy)


def _cell(s: dict, bold: bool) -> str:
    txt = f"{s['mean']:.4g} +- {s['std']:.3g}"
    return f"**{txt}**" if bold else txt


def _best(values: dict[str, float], metric: str) -> str | None:
    finite = {k: v for k, v in values.items() if np.isfinite(v)}
    if not finite:
        return None
    pick = max if metric in HIGHER_IS_BETTER else min
    return pick(finite, key=finite.get)


def table(runs: list[dict], metrics, title: str, rows_are_metrics: bool) -> str:
    methods = [method_of(r["policy"]) for r in runs]
    lines = [f"### {title}", ""]
    if rows_are_metrics:
        lines += ["| Metric | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
        for m in metrics:
            best = _best({method_of(r["policy"]): r["summary"][m]["mean"] for r in runs}, m)
            arrow = "(up)" if m in HIGHER_IS_BETTER else "(down)"
            lines.append(
                f"| {LABELS.get(m, m)} {arrow} | "
                + " | ".join(_cell(r["summary"][m], method_of(r["policy"]) == best) for r in runs)
                + " |"
            )
        lines.append("| Falls | " + " | ".join(falls(r) for r in runs) + " |")
        lines.append("| Success rate | " + " | ".join(f"{r['summary']['success']['mean']:.2f}" for r in runs) + " |")
    else:
        lines += [
            "| Method | "
            + " | ".join(f"{LABELS.get(m, m)} {'(up)' if m in HIGHER_IS_BETTER else '(down)'}" for m in metrics)
            + " | Falls | Success |",
            "|---|" + "---|" * (len(metrics) + 2),
        ]
        best = {m: _best({method_of(r["policy"]): r["summary"][m]["mean"] for r in runs}, m) for m in metrics}
        for r in runs:
            me = method_of(r["policy"])
            cells = [_cell(r["summary"][m], best[m] == me) for m in metrics]
            cells += [falls(r), f"{r['summary']['success']['mean']:.2f}"]
            lines.append(f"| {me} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _methods(runs: list[dict]) -> list[str]:
    found = {method_of(r["policy"]) for r in runs}
    return [m for m in ORDER if m in found] + sorted(found - set(ORDER))


def _terrains(runs: list[dict]) -> list[str]:
    from cmr_deploy.sim.terrain import TERRAINS

    found = {r["terrain"] for r in runs}
    return [t for t in TERRAINS if t in found] + sorted(found - set(TERRAINS))


def _pick(runs: list[dict], **kw) -> list[dict]:
    return [r for r in runs if all((method_of(r["policy"]) if k == "method" else r[k]) == v for k, v in kw.items())]


def terrain_level(runs: list[dict]) -> float | None:
    """The highest difficulty run with success rate >= 0.5 (None: none reaches it)."""
    ok = [r["difficulty"] for r in runs if r["summary"]["success"]["mean"] >= 0.5]
    return max(ok) if ok else None


def forward_tables(runs: list[dict], out: Path) -> Path | None:
    """forward.md: terrain levels per policy x terrain, and success per policy x difficulty per terrain."""
    fw = [r for r in runs if r["commands"] == "forward"]
    if not fw:
        return None
    lines = [
        "# Forward traverses",
        "",
        "Forward commands with a heading hold; success = the pelvis got GOAL m along its traverse direction before",
        "the episode ended. Terrain level = the highest difficulty run with success rate >= 0.5 (- : none).",
        "",
    ]
    methods, terrains = _methods(fw), _terrains(fw)
    for case in sorted({r["noise"] for r in fw}):
        sub = _pick(fw, noise=case)
        lines += [f"## Terrain level, noise case {case}", "", "| Policy | " + " | ".join(terrains) + " |"]
        lines.append("|---|" + "---|" * len(terrains))
        for me in methods:
            cells = []
            for t in terrains:
                rs = _pick(sub, method=me, terrain=t)
                lv = terrain_level(rs) if rs else None
                cells.append("n/a" if not rs else ("-" if lv is None else f"{lv:g}"))
            lines.append(f"| {me} | " + " | ".join(cells) + " |")
        lines.append("")
        for t in terrains:
            st = _pick(sub, terrain=t)
            diffs = sorted({r["difficulty"] for r in st})
            lines += [
                f"### {t}, noise case {case}: success rate (falls, mean progress m)",
                "",
                "| Policy | " + " | ".join(f"difficulty {d:g}" for d in diffs) + " |",
                "|---|" + "---|" * len(diffs),
            ]
            for me in methods:
                cells = []
                for d in diffs:
                    rs = _pick(st, method=me, difficulty=d)
                    if not rs:
                        cells.append("n/a")
                        continue
                    r = rs[0]
                    cells.append(
                        f"{r['summary']['success']['mean']:.2f} ({falls(r)}, {r['summary']['progress']['mean']:.1f})"
                    )
                lines.append(f"| {me} | " + " | ".join(cells) + " |")
            lines.append("")
    p = out / "forward.md"
    atomic_write_text(p, "\n".join(lines))
    return p


def significance_table(runs: list[dict], metrics=(*SEVEN, "fall_rate")) -> str | None:
    """Markdown: for every terrain and noise case with a CMR run, per metric and baseline, CMR - baseline
    = d +- se and whether |d| > 2 se (and which is better), from the runs' per-episode values."""
    lines = []
    for case in sorted({r["noise"] for r in runs}):
        for terrain in _terrains([r for r in runs if r["noise"] == case]):
            sub = [r for r in runs if r["noise"] == case and r["terrain"] == terrain]
            cmr = [r for r in sub if method_of(r["policy"]) == "CMR"]
            others = [r for r in sub if method_of(r["policy"]) not in ("CMR", "Teacher")]
            if not cmr or not others:
                continue
            c = cmr[0]
            lines += [f"### {terrain}, noise case {case} ({len(c['episodes'])} episodes each)", ""]
            lines += ["| Metric | " + " | ".join(f"CMR - {method_of(o['policy'])}" for o in others) + " |"]
            lines += ["|---|" + "---|" * len(others)]
            for m in metrics:
                cells = []
                for o in others:
                    d, se = difference([e[m] for e in c["episodes"]], [e[m] for e in o["episodes"]])
                    if not np.isfinite(se):
                        cells.append("n/a")
                        continue
                    if abs(d) > 2 * se:  # (se 0 with d != 0: every episode of each differs alike)
                        better = (d > 0) == (m in HIGHER_IS_BETTER)
                        verdict = "**CMR better**" if better else "**CMR worse**"
                    else:
                        verdict = "within 2 se"
                    cells.append(f"{d:+.4g} +- {se:.2g}: {verdict}")
                lines.append(f"| {LABELS.get(m, m)} | " + " | ".join(cells) + " |")
            lines.append("")
    return "\n".join(lines) if lines else None
