"""Evaluating one policy in the simulator: its episodes (batched, seeded) and their metrics, the
results files (schema, rows, CSV, provenance) and the Rerun recorder."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["RunConfig", "evaluate", "run_episodes", "RerunRecorder", "validate", "write_results"]
__getattr__ = lazy_api(
    __name__,
    {
        "RunConfig": "episodes",
        "evaluate": "episodes",
        "run_episodes": "episodes",
        "RerunRecorder": "record",
        "validate": "schema",
        "write_results": "results",
    },
)
