"""The one simulation path, for evaluation and training alike: the robot's MJCF bound by joint name
(`mjcf`), terrains with exact height functions, sensors (base state, height scanner, feet), the noise
cases, rewards, and `G1Env`, the batched environment."""

from cmr_deploy.core.lazy import lazy_api

__all__ = ["G1Env", "EnvConfig", "Robot", "Terrain", "make_terrain", "NoiseConfig", "DEFAULT_ROBOT"]
__getattr__ = lazy_api(
    __name__,
    {
        "G1Env": "env",
        "EnvConfig": "env",
        "Robot": "mjcf",
        "DEFAULT_ROBOT": "mjcf",
        "Terrain": "terrain",
        "make_terrain": "terrain",
        "NoiseConfig": "noise",
    },
)
