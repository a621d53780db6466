"""A robot's identified reality gap (`cmr-identify`'s identified.json) placed on each policy's margins (an
envelope's results, `cmr-sim2sim --sweep`): per axis both swept and identified, inside (the whole
identified interval within the margin), at the edge (the interval straddles it), beyond (the whole
interval past it), or not decided (the policy fails the axis's unperturbed run, or the sweep does not
reach the identified side)."""

from __future__ import annotations

from cmr_deploy.study.report.envelope import EFFECTIVE_NEUTRAL, NEUTRAL, levels, margin


def place(value: dict, m: tuple[float | None, float | None] | None, axis: str) -> str:
    """inside / edge / beyond / not decided for one identified {value, low, high} against (low, high) margins."""
    if m is None:
        return "not decided (fails unperturbed)"
    centre = EFFECTIVE_NEUTRAL.get(axis, NEUTRAL[axis])
    lo, hi = value["low"], value["high"]
    verdicts = []
    if hi > centre:  # the interval reaches above neutral: the high side's margin decides
        if m[1] is None:
            return "not decided (not swept above neutral)"
        verdicts.append("inside" if hi <= m[1] else ("beyond" if lo > m[1] else "edge"))
    if lo < centre:
        if m[0] is None:
            return "not decided (not swept below neutral)"
        verdicts.append("inside" if lo >= m[0] else ("beyond" if hi < m[0] else "edge"))
    order = ["inside", "edge", "beyond"]
    return max(verdicts, key=order.index) if verdicts else "inside"


def placements(identified: dict, runs: list[dict]) -> list[dict]:
    """One row per policy, setting and axis both swept and identified."""
    env = levels(runs)
    rows = []
    for axis, groups in sorted(env.items()):
        if axis not in identified:
            continue
        for (policy, setting), pts in sorted(groups.items()):
            m = margin(pts, axis)
            rows.append({"policy": policy, "setting": list(setting), "axis": axis, "margin": m,
                         "identified": {k: identified[axis][k] for k in ("value", "low", "high")},
                         "verdict": place(identified[axis], m, axis)})
    return rows


def markdown(rows: list[dict]) -> str:
    head = ("Each identified value (its interval: the fit's 95 % and the model error) on each policy's margin on "
            "the same axis: the farthest swept level, each side of neutral, at which the policy keeps falls <= 1 "
            "in 16 and tracking within 1.25x of its unperturbed run (envelope.md's rule). inside: the whole "
            "interval within the margin; edge: the interval straddles it; beyond: the whole interval past it "
            "(past the last level shown to pass, not necessarily where the policy fails).\n\n")
    lines = [
        "| policy | setting | axis | margin (low / high) | identified (interval) | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for r in rows:
        m = r["margin"]
        ms = "fails unperturbed" if m is None else " / ".join("-" if v is None else f"{v:g}" for v in m)
        i = r["identified"]
        s = r["setting"]
        lines.append(f"| {r['policy']} | {s[0]} d{s[1]:g}, noise {s[2]} | {r['axis']} | {ms} | "
                     f"{i['value']:.3g} ({i['low']:.3g} - {i['high']:.3g}) | {r['verdict']} |")
    return head + "\n".join(lines) + "\n"


COMPARED = ("fall_rate", "tracking_error_lin", "joint_power", "action_rate")


def policy_beside(policy, contract, identified_xml, perturb, episodes: int, duration: float, seed: int) -> dict:
    """The policy's cmr-sim2sim metrics on the identified model (its MJCF and --perturb values) beside the
    nominal one: the same episodes (seed, commands, noise), flat ground; per metric the means, the
    paired difference and its standard error, and whether it exceeds 2 se."""
    import math

    import numpy as np

    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.env import EnvConfig

    table = read_contract_file(contract) if contract else None
    pol = OnnxPolicy(policy, table, contract_source=contract and str(contract))
    cfg = dict(episodes=episodes, duration=duration, seed=seed)
    nominal = evaluate(pol, RunConfig(**cfg))
    ident = evaluate(pol, RunConfig(**cfg, perturb=perturb), EnvConfig(robot=identified_xml))
    rows = {}
    for k in COMPARED:
        a = np.array([e[k] for e in nominal["episodes"]], float)
        b = np.array([e[k] for e in ident["episodes"]], float)
        d = b - a
        se = float(np.std(d, ddof=1) / math.sqrt(d.size)) if d.size > 1 else float("nan")
        rows[k] = {"nominal": float(np.mean(a)), "identified": float(np.mean(b)), "difference": float(np.mean(d)),
                   "se": se, "beyond_2se": bool(abs(np.mean(d)) > 2 * se) if se == se else False}
    return {"episodes": episodes, "duration_s": duration, "seed": seed, "metrics": rows}


def beside_markdown(b: dict) -> str:
    lines = [f"The policy on the nominal model and on the identified one: {b['episodes']} paired episodes of "
             f"{b['duration_s']:g} s on flat ground (seed {b['seed']}); a difference beyond 2 standard errors of "
             "the paired differences is marked.\n", "| metric | nominal | identified | difference (se) |",
             "|---|---|---|---|"]
    for k, r in b["metrics"].items():
        mark = " **beyond 2 se**" if r["beyond_2se"] else ""
        diff = f"{r['difference']:+.3g} ({r['se']:.2g}){mark}"
        lines.append(f"| {k} | {r['nominal']:.4g} | {r['identified']:.4g} | {diff} |")
    return "\n".join(lines) + "\n"
