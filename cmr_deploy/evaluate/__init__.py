"""Evaluating one policy in the simulator: sim2sim episodes (batched, seeded) and their metrics, the
results files (schema, rows, CSV, provenance) and the Rerun recorder."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["RunConfig", "evaluate", "run_episodes", "RerunRecorder", "validate", "write_results"]
__getattr__ = lazy_api(
    __name__,
    {
        "RunConfig": "sim2sim",
        "evaluate": "sim2sim",
        "run_episodes": "sim2sim",
        "RerunRecorder": "record",
        "validate": "schema",
        "write_results": "results",
    },
)
