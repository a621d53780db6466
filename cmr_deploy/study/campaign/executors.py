"""Where a campaign's jobs run: in this process, in a process pool, or on Ray; rows come back in job order."""

from __future__ import annotations

import hashlib
import tempfile
from dataclasses import replace
from pathlib import Path

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.fileio import atomic_write_bytes, sha256_file
from cmr_deploy.core.progress import bar
from cmr_deploy.evaluate.episodes import BATCH
from cmr_deploy.study.campaign.jobs import _FILES, Job, batches, run_jobs

EXECUTORS = ("process", "ray")


def map_jobs(
    jobs: list[Job], workers: int = 1, executor: str = "process", ray_address: str | None = None, progress: bool = False
) -> list[dict]:
    """Run the jobs, batched (`batches`); rows come back in job order whatever the executor."""
    # with several workers, batches small enough that every worker gets a few: even load
    size = max(1, min(BATCH, -(-len(jobs) // (4 * workers)))) if workers > 1 else BATCH
    chunks = batches(jobs, size)
    with bar(len(jobs), enabled=progress) as pb:
        if executor == "ray":
            return _ray_map(chunks, workers, ray_address, pb)
        if workers <= 1:
            rows = []
            for c in chunks:
                rows.extend(run_jobs(c))
                pb.update(len(c))
            return rows
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(workers, mp_context=mp.get_context("forkserver")) as ex:
            futures = {ex.submit(run_jobs, c): len(c) for c in chunks}
            for f in as_completed(futures):
                pb.update(futures[f])
            return [row for f in futures for row in f.result()]


RAY_RETRIES = 3  # a job whose worker dies is run again (it is deterministic: the same episode comes back)


def _ray_map(chunks: list[list[Job]], workers: int, address: str | None, pb) -> list[dict]:
    """Batches of jobs as Ray tasks. Policy, contract and robot files go to the object store once and are
    written to each worker's cache, so nodes need no shared file system."""
    try:
        import ray
    except ImportError:
        raise CmrError("--executor ray needs ray: pip install 'cmr-deploy[ray]'") from None
    if not ray.is_initialized():
        kw = {"address": address} if address else {"num_cpus": workers, "include_dashboard": False}
        try:
            ray.init(log_to_driver=False, **kw)
        except (ConnectionError, RuntimeError, ValueError) as e:
            raise CmrError(f"--ray-address {address}: cannot join the Ray cluster ({one_line(e, 160)})") from None
    paths = {p for c in chunks for j in c for p in (j.policy, j.contract, j.robot) if p}
    files = {p: ray.put(Path(p).read_bytes()) for p in sorted(paths)}
    task = ray.remote(max_retries=RAY_RETRIES)(_run_shipped)
    refs = [task.remote(c, files[c[0].policy], files.get(c[0].contract), files.get(c[0].robot)) for c in chunks]
    size = {r: len(c) for r, c in zip(refs, chunks)}
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        pb.update(sum(size[r] for r in done))
    try:
        return [row for rows in ray.get(refs) for row in rows]
    except ray.exceptions.RayTaskError as e:
        cause = e.cause if isinstance(getattr(e, "cause", None), CmrError) else None
        raise (cause or CmrError(f"a Ray job failed ({one_line(e, 200)})")) from None


def _local_copy(path: str, data: bytes) -> str:
    """A file on this node with `data` and `path`'s name: `path` itself when it holds those bytes,
    else a copy in the node's cache (temporary folder / cmr-deploy-ray / sha256 / name)."""
    digest = hashlib.sha256(data).hexdigest()
    p = Path(path)
    if _FILES.get(("file", path), lambda: sha256_file(p) if p.is_file() else None) == digest:
        return path
    dst = Path(tempfile.gettempdir()) / "cmr-deploy-ray" / digest / p.name
    if not dst.is_file():
        atomic_write_bytes(dst, data)
    return str(dst)


def _run_shipped(chunk: list[Job], policy: bytes, contract: bytes | None, robot: bytes | None) -> list[dict]:
    """A Ray task: run_jobs on this node's copies of the batch's files (one policy, contract and robot)."""
    local = [
        replace(
            job,
            policy=_local_copy(job.policy, policy),
            contract=_local_copy(job.contract, contract) if job.contract else None,
            robot=_local_copy(job.robot, robot) if job.robot else None,
        )
        for job in chunk
    ]
    return run_jobs(local)
