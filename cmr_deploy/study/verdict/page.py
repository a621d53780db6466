"""What cmr-verdict writes: verdict.json for programs, verdict.html for a person (the verdict first, one
page), margins.png (each check's levels as run and decided)."""

from __future__ import annotations

import html
import json
from pathlib import Path

from cmr_deploy.study.verdict.compare import margin_words
from cmr_deploy.study.verdict.rule import FAIL, OPEN, PASS, clean_episodes_to_pass

COLOURS = {PASS: "#2e8b57", FAIL: "#c0392b", OPEN: "#999999"}


def rules_text(plan: dict) -> list[str]:
    a = plan["alpha"]
    return [
        f"A level passes when falls <= 1 in 16 episodes, tested sequentially (Wald's SPRT, a fall rate of 1/32 "
        f"against 1/8, alpha = beta = {a:g}: {clean_episodes_to_pass(a)} episodes without a fall pass, a few falls "
        "early fail), and tracking_error_lin <= 1.25x its reference's, at two standard errors.",
        f"Episodes of {plan['duration']:g} s (traverses 20 s) come in batches of {plan['batch']}, at most "
        f"{plan['cap']} per level (references {plan['reference_episodes']}); a level still undecided there is "
        "'not decided' and never counts as passing.",
        "A forward traverse's failure is a fall or not reaching the goal (4 m). A grid's edge is found by "
        "bisection, levels assumed monotone; a check's verdict is its required level's decision.",
    ]


def contract_summary(contract) -> dict:
    """What the policy's contract says, as the report shows it."""
    c = contract
    return {
        "name": c.name,
        "joints driven": len(c.joint_names),
        "action joints": len(c.action_joints or c.joint_names),
        "locked joints": len(c.locked_joints),
        "observation terms": [t.name for t in c.terms],
        "history": c.history.length if c.history else 0,
        "height map": f"{c.height_map.rows}x{c.height_map.cols}, {c.height_map.spacing:g} m" if c.height_map else "-",
        "policy rate Hz": round(1.0 / (c.sim_dt * c.decimation), 3),
        "kp range N m/rad": [min(c.kp), max(c.kp)],
        "kd range N m s/rad": [min(c.kd), max(c.kd)],
        "action scale": c.action_scale if isinstance(c.action_scale, float) else "per joint",
        "commands": c.commands or "project default",
        "recurrent": len(c.recurrent) > 0,
    }


def margins_figure(checks: list[dict], path: Path) -> Path:
    """Each grid check a row: its levels left (nominal) to right, coloured by decision, the required one
    outlined, unprobed levels blank."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [c for c in checks if c.get("grid")]
    fig, ax = plt.subplots(figsize=(10, 0.38 * len(rows) + 1.2))
    for i, c in enumerate(rows):
        decided = {x["level"]: x["decision"] for x in c["levels"]}
        for k, v in enumerate(c["grid"]):
            d = decided.get(v)
            face = COLOURS[d] if d else "white"
            ax.add_patch(plt.Rectangle((k, i - 0.35), 0.95, 0.7, facecolor=face, edgecolor="#444",
                                       linewidth=2.0 if v == c["required"] else 0.4))
            ax.text(k + 0.47, i, f"{v:g}", ha="center", va="center", fontsize=6,
                    color="white" if d in (PASS, FAIL) else "black")
    ax.set_yticks(range(len(rows)), [c["name"] for c in rows], fontsize=7)
    ax.set_xlim(0, max((len(c["grid"]) for c in rows), default=1))
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xticks([])
    ax.set_xlabel("levels, away from nominal (green pass, red fail, grey not decided, blank not run; thick: required)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _td(v) -> str:
    return f"<td>{html.escape(str(v))}</td>"


def _verdict_cell(v: str) -> str:
    return f'<td style="color:white;background:{COLOURS[v]}">{v}</td>'


def _margin(c: dict) -> str:
    return margin_words(c) if c.get("margin") else "-"


def _at_required(c: dict, unit: str = "m/s") -> str:
    """Falls and tracking at the required level, beside the reference's (a clip's tracking: rad of joint error)."""
    x = next((x for x in c["levels"] if x["level"] == c["required"]), None)
    if x is None:
        return "not run"
    what = {"forward": "failed traverses", "start": "failed episodes"}.get(c["kind"], "falls")
    what = "falls or lost clips" if unit == "rad" else what  # a clip's: its policy's termination rule too
    out = f"{what} {x['failures']}/{x['episodes']}, tracking {x['tracking_error_lin']:.3f} {unit}"
    if c["kind"] == "start":  # the first seconds of a run: the base's drift and the joints' power too
        out += f", drift {x['drift']:.3f} m/s, joint power {x['joint_power']:.1f} W"
    r = c.get("reference_stats")
    return out + (f" (reference {r['tracking_error_lin']:.3f}, falls {r['falls']}/{r['episodes']})" if r else "")


def write_html(v: dict, out: Path) -> Path:
    s, clip = v["summary"], v.get("motion")
    unit = "rad" if clip else "m/s"
    played = (f"<p>A motion clip: its first {clip['played_s']:g} s of {clip['clip_s']:g} s played after its hold at "
              f"frame 0; tracking is {html.escape(clip['tracking_error'])}.</p>") if clip else ""
    head = (f"<h1>Verdict: {html.escape(v['policy']['name'])}</h1><p style='font-size:1.3em'><b>{s[PASS]} pass, "
            f"{s[FAIL]} fail, {s[OPEN]} not decided</b> of {s['checks']} checks, on {v['episodes']} episodes "
            f"({v['wall_s']:.0f} s; budget {v['plan']['budget_s']:.0f} s"
            f"{', spent before every check was decided' if v['budget_spent'] else ''}).</p>{played}")
    rows = "".join(
        "<tr>" + _td(c["name"]) + _verdict_cell(c["verdict"]) + _td(f"{c['required']}") + _td(c["setting"])
        + _td(_at_required(c, unit)) + _td(c["episodes"]) + _td(_margin(c)) + _td(c.get("why_open", "")) + "</tr>"
        for c in v["checks"]
    )
    table = ("<table border=1 cellpadding=3 style='border-collapse:collapse'><tr><th>check</th><th>verdict</th>"
             "<th>required level</th><th>setting</th><th>at the required level</th><th>episodes</th>"
             "<th>margin (edge interval)</th><th></th></tr>"
             f"{rows}</table>")
    parts = [head, table, "<h2>The rule</h2><ul>" + "".join(f"<li>{html.escape(r)}</li>" for r in v["rules"]) + "</ul>",
             '<h2>Margins</h2><img src="margins.png" style="max-width:100%">']
    if v.get("identified"):
        r = "".join("<tr>" + _td(x["axis"]) + _td(x["margin"]) + _td(x["identified"]) + _td(x["verdict"]) + "</tr>"
                    for x in v["identified"])
        parts.append("<h2>The robot's identified gap on the margins</h2><table border=1 cellpadding=3><tr>"
                     "<th>axis</th><th>margin (low / high)</th><th>identified</th><th>placed</th></tr>"
                     f"{r}</table>")
    if "baseline" in v:
        b = v["baseline"]
        r = "".join("<tr>" + _td(x["check"]) + _td(x["what"]) + _td(x["change"]) + _td(x["detail"]) + "</tr>"
                    for x in b["findings"])
        parts.append(f"<h2>Against the baseline {html.escape(b['name'])}</h2><p>{b['worse_decided']} verdicts or "
                     f"margins worse (the exit code's); {b['worse']} worse and {b['better']} better findings in all, "
                     f"of {b['level_comparisons']} level-wise comparisons at 2 se (an equal policy shows about "
                     f"{b['level_comparisons'] / 40:.1f} worse by chance).</p><table border=1 cellpadding=3>"
                     "<tr><th>check</th><th>what</th>"
                     f"<th>change</th><th>detail</th></tr>{r}</table>")
    if v.get("recordings"):
        r = "".join(f"<li>{html.escape(x['tab'])}: {html.escape(x['check'])}, episode {x['episode']} "
                    f"({html.escape(x['why'])})</li>" for x in v["recordings"])
        parts.append(f"<h2>Worst episodes of the failed checks</h2><p>worst.rrd (rerun worst.rrd)</p><ul>{r}</ul>")
    parts.append("<h2>What the policy's contract says</h2><pre>" + html.escape(json.dumps(v["contract"], indent=1))
                 + "</pre>")
    parts.append("<h2>What produced it</h2><pre>" + html.escape(json.dumps(v["provenance"], indent=1)) + "</pre>")
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>cmr-verdict</title></head>"
            "<body style='font-family:sans-serif;max-width:1100px'>" + "".join(parts) + "</body></html>")
    path = out / "verdict.html"
    path.write_text(page)
    return path
