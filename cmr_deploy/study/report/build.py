"""cmr-report's job: validate and merge results files, then write every table and figure they support."""

from __future__ import annotations

import json
from pathlib import Path

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import atomic_write_bytes, atomic_write_text
from cmr_deploy.evaluate.provenance import contract_file
from cmr_deploy.evaluate.results import as_campaign
from cmr_deploy.study.report import clips
from cmr_deploy.study.report.envelope import envelope_outputs
from cmr_deploy.study.report.figures import (
    _plt,
    deviation_plot,
    impulse_outputs,
    progress_bars,
    radar,
    success_plot,
    tsne,
)
from cmr_deploy.study.report.tables import SEVEN, SIM2SIM, _terrains, forward_tables, significance_table, table


def robot_label(robot: dict | None) -> str:
    """The robot model a file's runs used, as the report names it: `project` for the package's G1,
    another by its file name and the first 8 digits of its sha256."""
    if not robot or robot["file"].startswith("cmr_deploy default"):
        return "project"
    return f"{Path(robot['file']).name} ({robot['sha256'][:8]})"


def load(paths) -> dict:
    """Validate every results file against the schema, then merge them into one campaign shape."""
    from cmr_deploy.evaluate.schema import validate

    paths = [paths] if isinstance(paths, str | Path) else list(paths)
    merged: dict = {"runs": [], "probe": [], "clips": []}
    for path in map(Path, paths):
        if not path.is_file():
            raise CmrError(f"results file not found: {path}")
        try:
            res = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise CmrError(f"results file {path}: not valid JSON ({one_line(e, 120)})") from None
        if isinstance(res, dict) and res.get("kind") == clips.KIND:  # a motion clip's (cmr-sim2sim on a clip)
            merged["clips"].append(clips.check(res, f"results file {path}"))
            continue
        validate(res, f"results file {path}")
        c = as_campaign(res)
        model = robot_label(c["provenance"].get("robot"))
        # policy files as results record them (repository-relative or bare names) are looked up from the
        # current folder, then beside the results file (the t-SNE reruns latent policies)
        contract = contract_file(c["provenance"])  # the --contract file the runs were made with, if one was given
        merged["runs"] += [dict(r, robot=model, results_dir=str(path.parent), contract_path=contract)
                           for r in c["runs"]]
        merged["probe"] += c.get("probe") or []
    return merged


def report(results_paths, out: str | Path, tsne_trajectories: int = 5, tsne_noise: str = "I") -> list[Path]:
    """Write every table and figure the results support into `out`; return their paths. Every input
    file is validated first: nothing is created when one is bad."""
    import tempfile

    res = load(results_paths)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise CmrError(f"-o {out}: exists and is not a folder")
    _plt()
    parent = out.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    # everything written beside first, then each file written into `out` atomically: a failure leaves no
    # half-written report
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=parent) as staged:
        written = _write(res, Path(staged), tsne_trajectories, tsne_noise)
        out.mkdir(exist_ok=True)
        final = []
        for p in written:
            dest = out / Path(p).relative_to(staged)
            atomic_write_bytes(dest, Path(p).read_bytes())
            final.append(dest)
        return final


def _write(res: dict, out: Path, tsne_trajectories: int, tsne_noise: str = "I") -> list[Path]:
    runs = [r for r in res["runs"] if r["commands"] == "random"]
    written = []
    case_i = [r for r in runs if r["noise"] == "I"]
    if case_i:
        terrain = "flat" if any(r["terrain"] == "flat" for r in case_i) else case_i[0]["terrain"]
        sub = [r for r in case_i if r["terrain"] == terrain]
        p = out / "sim2sim.md"
        atomic_write_text(p, table(sub, SIM2SIM, f"Sim-to-sim (MuJoCo), noise case I, {terrain}", True))
        written.append(p)
    for case in sorted({r["noise"] for r in runs}):
        parts = []
        for terrain in _terrains([r for r in runs if r["noise"] == case]):
            for d in sorted({r["difficulty"] for r in runs if r["noise"] == case and r["terrain"] == terrain}):
                sub = [r for r in runs if r["noise"] == case and r["terrain"] == terrain and r["difficulty"] == d]
                title = f"{terrain}" + ("" if terrain == "flat" else f" (difficulty {d:g})") + f", noise case {case}"
                parts.append(table(sub, SEVEN, title + ", random commands", False))
        p = out / f"noise_{case.replace(' ', '_').replace(',', '')}.md"
        atomic_write_text(p, "\n".join(parts))
        written.append(p)
    sig = significance_table(runs)
    if sig:
        p = out / "significance.md"
        head = "Differences of means over episodes; se = sqrt(s_cmr^2 / n + s_baseline^2 / n).\n\n"
        atomic_write_text(p, head + sig)
        written.append(p)
    for fig in (
        forward_tables(res["runs"], out),
        success_plot(res["runs"], out),
        progress_bars(res["runs"], out),
        radar(runs, "III", out),
        tsne(runs, out, tsne_trajectories, tsne_noise) if tsne_trajectories else None,
        deviation_plot(res.get("probe", []), out),
    ):
        if fig is not None:
            written.append(fig)
    written += impulse_outputs(res.get("probe", []), out)
    written += envelope_outputs(res["runs"], out)
    table_of_clips = clips.write(res.get("clips", []), out)
    return written + ([table_of_clips] if table_of_clips else [])
