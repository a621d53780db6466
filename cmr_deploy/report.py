"""cmr-report: the paper's tables and figures from cmr-sim2sim results files (merged).

Tables (markdown, mean +- std over episodes, best in bold: lowest, or highest for distance; every
table also gives falls as count / episodes and the success rate), from random-command runs:
  sim2sim.md        tracking error, DoF velocity, action rate, joint power per method (noise case I,
                    flat terrain when present), as the paper's sim-to-sim table
  noise_<case>.md   all seven metrics per method and terrain, one file per noise case
and from forward runs:
  forward.md        terrain level per policy x terrain and success per policy x difficulty, per case
  significance.md   per terrain, noise case and metric: CMR's difference to each baseline and whether
                    it exceeds two standard errors of the difference
Figures (PNG, matplotlib): success against difficulty (forward; 95 % Wilson intervals), forward
progress per terrain and method, a radar chart of the metrics under noise case III, a t-SNE
(scikit-learn) of latents along five trajectories of each latent policy under noise case I, and
the contraction probe's latent deviation against time when the results hold a probe.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cmr_deploy.campaign import as_campaign, falls
from cmr_deploy.errors import CmrError, one_line
from cmr_deploy.fileio import atomic_write_bytes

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


def method_of(policy: str) -> str:
    head = policy.split("_")[0].lower()
    return METHOD_NAMES.get(head, policy)


def load(paths) -> dict:
    """Validate every results file against the schema, then merge them into one campaign shape."""
    from cmr_deploy.schema import validate

    paths = [paths] if isinstance(paths, str | Path) else list(paths)
    merged: dict = {"runs": [], "probe": []}
    for path in map(Path, paths):
        if not path.is_file():
            raise CmrError(f"results file not found: {path}")
        try:
            res = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise CmrError(f"results file {path}: not valid JSON ({one_line(e, 120)})") from None
        validate(res, f"results file {path}")
        c = as_campaign(res)
        merged["runs"] += c["runs"]
        merged["probe"] += c.get("probe") or []
    return merged


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion k / n (95 % for z = 1.96)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    c = z * z / n
    mid = (p + c / 2) / (1 + c)
    half = z * np.sqrt(p * (1 - p) / n + c / (4 * n)) / (1 + c)
    return float(max(0.0, mid - half)), float(min(1.0, mid + half))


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


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise CmrError("cmr-report needs matplotlib and scikit-learn: pip install 'cmr-deploy[report]'") from None
    return plt


def _save(fig, path: Path) -> Path:
    """Write the figure as PNG atomically, close it, return the path."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path


def radar(runs: list[dict], case: str, out: Path) -> Path | None:
    plt = _plt()
    sub = [r for r in runs if r["noise"] == case]
    if not sub:
        return None
    terrain = "uneven" if any(r["terrain"] == "uneven" for r in sub) else sub[0]["terrain"]
    sub = [r for r in sub if r["terrain"] == terrain]
    ang = np.linspace(0, 2 * np.pi, len(SEVEN), endpoint=False)
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(polar=True)
    for r in sub:
        # score per metric in (0, 1]: best method 1; lower-is-better metrics inverted
        vals = []
        for m in SEVEN:
            allv = np.array([x["summary"][m]["mean"] for x in sub], float)
            v = r["summary"][m]["mean"]
            if m in HIGHER_IS_BETTER:
                vals.append(v / np.nanmax(allv) if np.nanmax(allv) > 0 else 0.0)
            else:
                vals.append(np.nanmin(allv) / v if v > 0 else 1.0)
        vals = np.array(vals + vals[:1])
        ax.plot(np.append(ang, ang[0]), vals, label=method_of(r["policy"]))
        ax.fill(np.append(ang, ang[0]), vals, alpha=0.1)
    ax.set_xticks(ang, [LABELS[m] for m in SEVEN], fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_title(f"Noise case {case}, {terrain} (1 = best)")
    ax.legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.3, -0.1))
    return _save(fig, out / f"radar_noise_{case}.png")


def latent_trajectories(policy_path: str, n: int = 5, duration: float = 10.0, seed: int = 0) -> list[np.ndarray]:
    """Latents along `n` trajectories under noise case I on uneven terrain."""
    from cmr_deploy.noise import NoiseConfig
    from cmr_deploy.policy import OnnxPolicy
    from cmr_deploy.sim2sim import RunConfig, make_env, run_episode

    pol = OnnxPolicy(policy_path)
    cfg = RunConfig(episodes=n, duration=duration, seed=seed, terrain="uneven", noise=NoiseConfig.from_case("I"))
    env = make_env(pol.contract, cfg)
    out = []
    for i in range(n):
        zs: list[np.ndarray] = []
        run_episode(env, pol, cfg, i, on_step=lambda e, o, a, z, zs=zs: zs.append(z.copy()))
        out.append(np.asarray(zs))
    return out


def tsne(runs: list[dict], out: Path, n: int = 5) -> Path | None:
    plt = _plt()
    try:
        from sklearn.manifold import TSNE
    except ImportError:
        raise CmrError("cmr-report needs scikit-learn for the t-SNE: pip install 'cmr-deploy[report]'") from None
    from cmr_deploy.policy import OnnxPolicy

    paths = {}
    for r in runs:
        p = r.get("policy_path")
        if p and Path(p).is_file() and OnnxPolicy(p).contract.latent_output:
            paths[method_of(r["policy"])] = p
    if not paths:
        return None
    fig, axes = plt.subplots(1, len(paths), figsize=(4.5 * len(paths), 4), squeeze=False)
    for ax, (me, p) in zip(axes[0], sorted(paths.items())):
        trajs = latent_trajectories(p, n)
        z = np.concatenate(trajs)
        perplexity = float(min(30, max(2, len(z) - 1)))
        emb = TSNE(n_components=2, perplexity=perplexity, random_state=0, init="pca").fit_transform(z)
        i = 0
        for k, tr in enumerate(trajs):
            ax.plot(emb[i : i + len(tr), 0], emb[i : i + len(tr), 1], ".-", ms=2, lw=0.5, label=f"traj {k}")
            i += len(tr)
        ax.set_title(f"{me}: latent t-SNE, noise case I")
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0][0].legend(fontsize=7)
    return _save(fig, out / "latent_tsne.png")


def impulse_outputs(probes: list[dict], out: Path) -> list[Path]:
    """probe.md (both probe modes, per method and noise case) and latent_impulse.png (the impulse
    response d_t / d_t0 against steps after the perturbed frame)."""
    fresh = [p for p in probes if p.get("mode", "fresh") == "fresh"]
    imp = [p for p in probes if p.get("mode") == "impulse"]
    if not fresh and not imp:
        return []
    lines = ["# Contraction probe", ""]
    if fresh:
        lines += [
            "## Fresh noise every step (s_t, s'_t independent draws each step)",
            "",
            "| Method | Noise | Contraction factor | Lipschitz ratio | Relative deviation |",
            "|---|---|---|---|---|",
        ]
        for p in fresh:
            lines.append(f"| {method_of(p['policy'])} | {p['noise']} | {p['contraction_factor']:.3f} | "
                         f"{p['lipschitz_ratio']:.3f} | {p['relative_deviation']:.3f} |")  # fmt: skip
        lines.append("")
    if imp:
        lines += [
            "## Impulse (one perturbed frame at t0, carried by the history)",
            "",
            "| Method | Noise | History | Per-step decay | Area (steps) | Episodes |",
            "|---|---|---|---|---|---|",
        ]
        for p in imp:
            lines.append(f"| {method_of(p['policy'])} | {p['noise']} | {p['history']} | {p['decay_factor']:.3f} | "
                         f"{p['area']:.2f} | {p['episodes_used']} |")  # fmt: skip
    written = [out / "probe.md"]
    atomic_write_bytes(written[0], ("\n".join(lines) + "\n").encode())
    if imp:
        plt = _plt()
        cases = sorted({p["noise"] for p in imp})
        fig, axes = plt.subplots(1, len(cases), figsize=(4.5 * len(cases), 3.2), squeeze=False)
        for ax, case in zip(axes[0], cases):
            for p in (p for p in imp if p["noise"] == case and p["response"]):
                ax.plot(np.arange(len(p["response"])), p["response"], ".-", label=method_of(p["policy"]))
                ax.axvline(p["history"] - 0.5, color="grey", lw=0.5)
            ax.set_xlabel("steps after the perturbed frame")
            ax.set_ylabel("d_t / d_t0")
            ax.set_title(f"Impulse response, noise case {case}")
            ax.legend(fontsize=8)
        written.append(_save(fig, out / "latent_impulse.png"))
    return written


def deviation_plot(probes: list[dict], out: Path) -> Path | None:
    plt = _plt()
    probes = [p for p in probes if p.get("mode", "fresh") == "fresh"]
    if not probes:
        return None
    cases = sorted({p["noise"] for p in probes})
    fig, axes = plt.subplots(1, len(cases), figsize=(5 * len(cases), 3.4), squeeze=False)
    for ax, case in zip(axes[0], cases):
        for p in (p for p in probes if p["noise"] == case):
            d = np.array([np.nan if v is None else v for v in p["deviation"]])
            ax.plot(
                np.arange(len(d)) * p["dt"], d, label=f"{method_of(p['policy'])} (kappa^ {p['contraction_factor']:.2f})"
            )
        ax.set_xlabel("time (s)")
        ax.set_ylabel("||phi(s) - phi(s')||")
        ax.set_title(f"Latent deviation, noise case {case}")
        ax.legend(fontsize=8)
    return _save(fig, out / "latent_deviation.png")


ORDER = ("CMR", "HIM", "LCP", "Naive PPO", "Teacher")


def _methods(runs: list[dict]) -> list[str]:
    found = {method_of(r["policy"]) for r in runs}
    return [m for m in ORDER if m in found] + sorted(found - set(ORDER))


def _terrains(runs: list[dict]) -> list[str]:
    from cmr_deploy.terrain import TERRAINS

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
    atomic_write_bytes(p, "\n".join(lines).encode())
    return p


def success_plot(runs: list[dict], out: Path) -> Path | None:
    """success_vs_difficulty.png: a panel per terrain (a row per noise case), a line per policy, 95 %
    Wilson intervals of the success rate."""
    fw = [r for r in runs if r["commands"] == "forward"]
    if not fw:
        return None
    plt = _plt()
    cases, terrains, methods = sorted({r["noise"] for r in fw}), _terrains(fw), _methods(fw)
    fig, axes = plt.subplots(
        len(cases), len(terrains), figsize=(3.2 * len(terrains), 2.8 * len(cases)), squeeze=False, sharey=True
    )
    for i, case in enumerate(cases):
        for j, t in enumerate(terrains):
            ax = axes[i][j]
            for k, me in enumerate(methods):
                rs = sorted(_pick(fw, noise=case, terrain=t, method=me), key=lambda r: r["difficulty"])
                if not rs:
                    continue
                d = np.array([r["difficulty"] for r in rs]) + (k - len(methods) / 2) * 0.008  # dodge
                n = [len(r["episodes"]) for r in rs]
                ks = [int(round(r["summary"]["success"]["mean"] * m)) for r, m in zip(rs, n)]
                p = np.array([a / b for a, b in zip(ks, n)])
                ci = np.array([wilson(a, b) for a, b in zip(ks, n)])
                ax.errorbar(d, p, yerr=[p - ci[:, 0], ci[:, 1] - p], marker="o", ms=3, capsize=2, label=me)
            ax.set_ylim(-0.05, 1.05)
            ax.set_title(f"{t}, case {case}", fontsize=9)
            if i == len(cases) - 1:
                ax.set_xlabel("difficulty")
            if j == 0:
                ax.set_ylabel("success rate")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return _save(fig, out / "success_vs_difficulty.png")


def progress_bars(runs: list[dict], out: Path) -> Path | None:
    """progress_by_terrain.png: forward progress per terrain and method, per noise case, averaged over
    the difficulties run (mean +- std over the difficulties' means)."""
    fw = [r for r in runs if r["commands"] == "forward"]
    if not fw:
        return None
    plt = _plt()
    cases, terrains, methods = sorted({r["noise"] for r in fw}), _terrains(fw), _methods(fw)
    fig, axes = plt.subplots(1, len(cases), figsize=(6 * len(cases), 3.6), squeeze=False)
    w = 0.8 / max(len(methods), 1)
    for ax, case in zip(axes[0], cases):
        for k, me in enumerate(methods):
            vals = []
            for t in terrains:
                rs = _pick(fw, noise=case, terrain=t, method=me)
                vals.append([r["summary"]["progress"]["mean"] for r in rs] or [np.nan])
            ax.bar(
                np.arange(len(terrains)) + k * w,
                [np.mean(v) for v in vals],
                w,
                yerr=[np.std(v) for v in vals],
                label=me,
                capsize=2,
            )
        ax.set_xticks(np.arange(len(terrains)) + w * (len(methods) - 1) / 2, terrains, rotation=20)
        ax.set_ylabel("forward progress (m)")
        ax.set_title(f"Forward traverses, noise case {case} (mean over difficulties)")
        ax.legend(fontsize=8)
    return _save(fig, out / "progress_by_terrain.png")


def difference(a: list[float], b: list[float]) -> tuple[float, float]:
    """(mean(a) - mean(b), its standard error sqrt(s_a^2 / n_a + s_b^2 / n_b)), sample variances."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2:
        return float("nan"), float("nan")
    return float(a.mean() - b.mean()), float(np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size))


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


def report(results_paths, out: str | Path, tsne_trajectories: int = 5) -> list[Path]:
    """Write every table and figure the results support into `out`; return their paths. Every input
    file is validated first: nothing is created when one is bad."""
    res = load(results_paths)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CmrError(f"-o {out}: exists and is not a folder")
    _plt()
    out.mkdir(parents=True, exist_ok=True)
    runs = [r for r in res["runs"] if r["commands"] == "random"]
    written = []
    case_i = [r for r in runs if r["noise"] == "I"]
    if case_i:
        terrain = "flat" if any(r["terrain"] == "flat" for r in case_i) else case_i[0]["terrain"]
        sub = [r for r in case_i if r["terrain"] == terrain]
        p = out / "sim2sim.md"
        atomic_write_bytes(p, table(sub, SIM2SIM, f"Sim-to-sim (MuJoCo), noise case I, {terrain}", True).encode())
        written.append(p)
    for case in sorted({r["noise"] for r in runs}):
        parts = []
        for terrain in _terrains([r for r in runs if r["noise"] == case]):
            for d in sorted({r["difficulty"] for r in runs if r["noise"] == case and r["terrain"] == terrain}):
                sub = [r for r in runs if r["noise"] == case and r["terrain"] == terrain and r["difficulty"] == d]
                title = f"{terrain}" + ("" if terrain == "flat" else f" (difficulty {d:g})") + f", noise case {case}"
                parts.append(table(sub, SEVEN, title + ", random commands", False))
        p = out / f"noise_{case.replace(' ', '_').replace(',', '')}.md"
        atomic_write_bytes(p, "\n".join(parts).encode())
        written.append(p)
    sig = significance_table(runs)
    if sig:
        p = out / "significance.md"
        head = "Differences of means over episodes; se = sqrt(s_cmr^2 / n + s_baseline^2 / n).\n\n"
        atomic_write_bytes(p, (head + sig).encode())
        written.append(p)
    for fig in (
        forward_tables(res["runs"], out),
        success_plot(res["runs"], out),
        progress_bars(res["runs"], out),
        radar(runs, "III", out),
        tsne(runs, out, tsne_trajectories) if tsne_trajectories else None,
        deviation_plot(res.get("probe", []), out),
    ):
        if fig is not None:
            written.append(fig)
    written += impulse_outputs(res.get("probe", []), out)
    return written
