"""The report's figures (PNG, matplotlib): radar, t-SNE of latents, impulse response, probe deviation,
success against difficulty, forward progress."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import atomic_write_bytes, atomic_write_text
from cmr_deploy.study.report.stats import wilson
from cmr_deploy.study.report.tables import HIGHER_IS_BETTER, LABELS, SEVEN, _methods, _pick, _terrains, method_of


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


def _policy(path: str, contract: str | None):
    """The policy a results file ran, with the contract it ran with (its provenance's, e.g. a deploy config)."""
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy

    return OnnxPolicy(path, read_contract_file(contract) if contract else None, contract_source=contract)


def latent_trajectories(policy_path: str, n: int = 5, duration: float = 10.0, seed: int = 0,
                        contract: str | None = None, noise: str = "I") -> list[np.ndarray]:
    """Latents along `n` trajectories under noise case `noise` on uneven terrain."""
    from cmr_deploy.evaluate.episodes import make_env, run_episode
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.sim.noise import NoiseConfig

    pol = _policy(policy_path, contract)
    cfg = RunConfig(episodes=n, duration=duration, seed=seed, terrain="uneven", noise=NoiseConfig.from_case(noise))
    env = make_env(pol.contract, cfg)
    out = []
    for i in range(n):
        zs: list[np.ndarray] = []
        run_episode(env, pol, cfg, i, on_step=lambda e, o, a, z, zs=zs: zs.append(z.copy()))
        out.append(np.asarray(zs))
    return out


def tsne(runs: list[dict], out: Path, n: int = 5, noise: str = "I") -> Path | None:
    """latent_tsne.png: each latent policy's latents along `n` trajectories (uneven ground, noise case
    `noise`), embedded by t-SNE, one panel per method."""
    plt = _plt()
    try:
        from sklearn.manifold import TSNE
    except ImportError:
        raise CmrError("cmr-report needs scikit-learn for the t-SNE: pip install 'cmr-deploy[report]'") from None
    def found(f: str | None, r: dict) -> str | None:
        """A file a results file names: as given (from the current folder), else beside the results file."""
        if f and not Path(f).is_file() and r.get("results_dir"):
            return str(Path(r["results_dir"]) / Path(f).name)
        return f

    paths = {}
    for r in runs:
        p, c = found(r.get("policy_path"), r), found(r.get("contract_path"), r)
        if c and not Path(c).is_file():
            continue  # its contract is not where the results say: no latents to draw for it
        if p and Path(p).is_file() and _policy(p, c).contract.latent_output:
            paths[method_of(r["policy"])] = (p, c)
    if not paths:
        return None
    fig, axes = plt.subplots(1, len(paths), figsize=(4.5 * len(paths), 4), squeeze=False)
    for ax, (me, (p, c)) in zip(axes[0], sorted(paths.items())):
        trajs = latent_trajectories(p, n, contract=c, noise=noise)
        z = np.concatenate(trajs)
        perplexity = float(min(30, max(2, len(z) - 1)))
        emb = TSNE(n_components=2, perplexity=perplexity, random_state=0, init="pca").fit_transform(z)
        i = 0
        for k, tr in enumerate(trajs):
            ax.plot(emb[i : i + len(tr), 0], emb[i : i + len(tr), 1], ".-", ms=2, lw=0.5, label=f"traj {k}")
            i += len(tr)
        ax.set_title(f"{me}: latent t-SNE, noise case {noise}")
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
            lines.append(f"| {method_of(p['policy'])} | {p['noise']} | {_fig(p, 'contraction_factor')} | "
                         f"{_fig(p, 'lipschitz_ratio')} | {_fig(p, 'relative_deviation')} |")
        lines.append("")
    if imp:
        lines += [
            "## Impulse (one perturbed frame at t0, carried by the history)",
            "",
            "| Method | Noise | History | Per-step decay | Area (steps) | Episodes |",
            "|---|---|---|---|---|---|",
        ]
        for p in imp:
            lines.append(f"| {method_of(p['policy'])} | {p['noise']} | {p['history']} | {_fig(p, 'decay_factor')} | "
                         f"{_fig(p, 'area', '.2f')} | {p['episodes_used']} |")
    written = [out / "probe.md"]
    atomic_write_text(written[0], "\n".join(lines) + "\n")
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


def _fig(p: dict, key: str, spec: str = ".3f") -> str:
    """A probe's figure as the tables show it; "-" where it has none (null in a results file, NaN in older ones)."""
    v = p.get(key)
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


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
            kappa = _fig(p, "contraction_factor", ".2f")
            ax.plot(np.arange(len(d)) * p["dt"], d, label=f"{method_of(p['policy'])} (kappa^ {kappa})")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("||phi(s) - phi(s')||")
        ax.set_title(f"Latent deviation, noise case {case}")
        ax.legend(fontsize=8)
    return _save(fig, out / "latent_deviation.png")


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
