"""A campaign run: every job, summarized per policy, terrain, difficulty, noise and commands, with its
provenance; or recorded into one .rrd."""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import AtomicOutput, sha256_file
from cmr_deploy.core.portable import portable_path
from cmr_deploy.evaluate.metrics import summarize
from cmr_deploy.evaluate.schema import SCHEMA_VERSION
from cmr_deploy.study.campaign.executors import EXECUTORS, map_jobs
from cmr_deploy.study.campaign.jobs import Job


def run_campaign(
    jobs: list[Job],
    workers: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: bool = False,
) -> dict:
    """Run every job; summarize per (policy, terrain, difficulty, noise, commands) over seeds and episodes."""
    if executor not in EXECUTORS:
        raise CmrError(f"unknown executor '{executor}' (known: {', '.join(EXECUTORS)})")
    if workers < 1:
        raise CmrError(f"--workers must be >= 1, found {workers}")
    rows = map_jobs(jobs, workers, executor, ray_address, progress)
    groups: dict[tuple, list[dict]] = {}
    for job, row in zip(jobs, rows):
        groups.setdefault(job.group, []).append(row)
    runs = []
    for (pol, terrain, difficulty, noise, mode, perturb), eps in groups.items():
        run = {
            "policy": Path(pol).stem,
            "policy_path": portable_path(pol),  # repository-relative, or the bare name: no machine's paths
            "terrain": terrain,
            "difficulty": difficulty,
            "noise": noise,
            "commands": mode,
            "summary": summarize(eps),
            "episodes": eps,
        }
        if not perturb.neutral:  # the axes away from neutral, by name (sim.perturb)
            run["perturb"] = perturb.changed()
        runs.append(run)
    return {
        "schema_version": SCHEMA_VERSION,
        "runs": runs,
        "provenance": campaign_provenance(jobs, workers, executor),
    }


def record_campaign(jobs: list[Job], rrd: Path, workers: int = 1, progress: bool = False) -> dict:
    """run_campaign with every episode recorded into one .rrd: each job writes its own part (in its
    worker) under one recording id, then the parts and a blueprint with a tab per episode are merged
    (`rerun rrd merge`) and moved into place; an interrupted campaign keeps what it recorded."""
    import shutil
    import subprocess
    import sys
    import uuid

    from cmr_deploy.evaluate.record import EpisodeTab, RerunRecorder, blueprint

    rrd = Path(rrd)
    parts = rrd.with_name(f".{rrd.name}.parts")
    shutil.rmtree(parts, ignore_errors=True)
    parts.mkdir(parents=True)
    rid = str(uuid.uuid4())
    jobs = [
        replace(j, rrd_part=str(parts / f"{k:06d}.rrd"), recording_id=rid, record_index=k) for k, j in enumerate(jobs)
    ]
    result = None
    try:
        result = run_campaign(jobs, workers=workers, progress=progress)
    finally:
        meta = RerunRecorder(rrd=parts / "meta.rrd", recording_id=rid, send_blueprint=False)
        tabs = [EpisodeTab(f"episodes/{j.record_index:03d}", j.label, f"world/{j.terrain_key}") for j in jobs]
        meta.rec.send_blueprint(blueprint(tabs))
        if result is not None:
            meta.campaign_summary(result)
        meta.close()
        # the blueprint first, as in a single run's recording: the viewer applies its 3D eye before the data
        files = [str(parts / "meta.rrd"), *sorted(str(p) for p in parts.glob("0*.rrd"))]
        with AtomicOutput(rrd) as tmp:
            merged = subprocess.run(
                [sys.executable, "-m", "rerun", "rrd", "merge", *files, "-o", str(tmp)], capture_output=True, text=True
            )
            shutil.rmtree(parts, ignore_errors=True)
            if merged.returncode != 0:
                raise CmrError(f"--rrd {rrd}: merging the episodes' recordings failed ({one_line(merged.stderr, 200)})")
    return result


def campaign_provenance(jobs: list[Job], workers: int, executor: str) -> dict:
    from cmr_deploy.core import smoke
    from cmr_deploy.evaluate.provenance import contract_source, git_commit, robot_provenance, unpinned, versions

    pols = sorted({j.policy for j in jobs})
    j0 = jobs[0]
    return {
        "policies": {Path(p).stem: {"path": portable_path(p), "sha256": sha256_file(p)} for p in pols},
        "contract_source": contract_source(j0.contract),  # every job's: make_jobs gives them one --contract
        "robot": robot_provenance(j0.robot),
        "terrains": sorted({j.terrain for j in jobs}),
        "difficulties": sorted({j.difficulty for j in jobs}),
        "noise": {j.noise.label: asdict(j.noise) for j in jobs},
        "seeds": sorted({j.seed for j in jobs}),
        "episodes_per_seed": max(j.episode for j in jobs) + 1,
        "duration": j0.duration,
        "resample": j0.resample,
        "commands": sorted({j.mode for j in jobs}),
        "forward_speed": j0.forward_speed,
        "stand_share": j0.stand_share,
        "command_ranges": asdict(j0.commands),
        "workers": workers,
        "executor": executor,
        "versions": versions(),
        "unpinned": unpinned(),  # pinned libraries installed at another version than pyproject.toml's pin
        "smoke": smoke.active(),  # CMR_SMOKE: a smoke run's numbers, no measurement
        "git_commit": git_commit(),
    }
