"""Evaluation campaigns: policies x terrains x noise cases x seeds x episodes, as independent jobs.

Each job is one episode, fully determined by its fields (terrain from the seed, commands and noise
from SeedSequence([seed, episode])), so its numbers do not depend on which process runs it, on the
worker count or on the episodes batched with it. Consecutive jobs that share an environment (policy,
terrain, seed, noise, commands) run together, up to `episodes.BATCH` at once on one batched
environment (recorded jobs one at a time). Jobs run in this process, in a process pool (`workers`),
or on Ray (`executor="ray"`, the optional `ray` extra), and come back in job order.
"""

from cmr_deploy.study.campaign.executors import EXECUTORS, RAY_RETRIES, map_jobs
from cmr_deploy.study.campaign.jobs import NEUTRAL, Job, Lru, batches, make_jobs, run_job, run_jobs
from cmr_deploy.study.campaign.run import campaign_provenance, record_campaign, run_campaign

__all__ = [
    "EXECUTORS",
    "NEUTRAL",
    "RAY_RETRIES",
    "Job",
    "Lru",
    "batches",
    "campaign_provenance",
    "make_jobs",
    "map_jobs",
    "record_campaign",
    "run_campaign",
    "run_job",
    "run_jobs",
]
