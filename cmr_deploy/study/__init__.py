"""Studies over many evaluations: campaigns (process pool, Ray), what cmr-sim2sim does with its options,
the contraction probe, the CI regression and the report's tables and figures (`report/`)."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["make_jobs", "run_campaign", "impulse", "Sim2simOptions", "run_sim2sim"]
__getattr__ = lazy_api(
    __name__,
    {
        "make_jobs": "campaign",
        "run_campaign": "campaign",
        "impulse": "probe",
        "Sim2simOptions": "sim2sim_run",
        "run_sim2sim": "sim2sim_run",
    },
)
