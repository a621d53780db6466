"""The robot description as a file: where the project's G1 model lies (package data in a wheel,
robots/g1_mjcf/ in a checkout) and how an MJCF is parsed, with one-line errors. Below the simulator
wing, so the robot's runtime reads joint ranges and effort limits from the same file without it."""

from __future__ import annotations

from pathlib import Path

import mujoco

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.paths import PACKAGE, REPO


def _robots_dir() -> Path:
    """The project's G1 model: package data in an installed wheel, robots/g1_mjcf/ in a checkout."""
    installed = PACKAGE / "robots"
    if (installed / "g1_29dof.xml").is_file():
        return installed
    return REPO / "robots" / "g1_mjcf"


ROBOTS_DIR = _robots_dir()
DEFAULT_ROBOT = ROBOTS_DIR / "g1_29dof.xml"


def load_spec(path: str | Path) -> mujoco.MjSpec:
    """Parse an MJCF file into an MjSpec; a one-line CmrError if it is missing or malformed."""
    path = Path(path)
    if path.is_dir():
        raise CmrError(f"robot file {path}: is a folder, expected an MJCF (.xml) file")
    if not path.is_file():
        raise CmrError(f"robot file not found: {path}")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # mujoco raises ValueError with a multi-line message
        raise CmrError(f"robot file {path}: {one_line(e)}") from None


def compile_robot(path: str | Path | None = None) -> mujoco.MjModel:
    """The robot file (the project's G1 when None) compiled: joint ranges and effort limits by name."""
    return load_spec(Path(path) if path else DEFAULT_ROBOT).compile()


def _contracts_dir() -> Path:
    """The example contracts (the teacher's among them): package data in a wheel, examples/contracts/ in a checkout."""
    installed = PACKAGE / "contracts"
    if (installed / "holosoma_ppo_g1_29dof.toml").is_file():
        return installed
    return REPO / "examples" / "contracts"


CONTRACTS_DIR = _contracts_dir()
TEACHER_CONTRACT = CONTRACTS_DIR / "holosoma_ppo_g1_29dof.toml"  # ../shared's blind Holosoma teacher, complete
