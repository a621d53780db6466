"""The robot description as a file: where the project's G1 model lies (package data in a wheel,
robots/g1_mjcf/ in a checkout) and how an MJCF is parsed, with one-line errors. Below the simulator
wing, so the robot's runtime reads joint ranges and effort limits from the same file without it."""

from __future__ import annotations

from pathlib import Path

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.paths import PACKAGE, REPO


def _shipped(installed: str, checkout: str, probe: str) -> Path:
    """A data folder: package data in an installed wheel (cmr_deploy/<installed>), else the checkout's."""
    found = PACKAGE / installed
    return found if (found / probe).is_file() else REPO / checkout


ROBOTS_DIR = _shipped("robots", "robots/g1_mjcf", "g1_29dof.xml")  # the project's G1 model
DEFAULT_ROBOT = ROBOTS_DIR / "g1_29dof.xml"


def shipped_models() -> list[str]:
    """The G1 models shipped with the package (robots/g1_mjcf/): the 29-DOF G1 and its variants' models."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("g1_*.xml"))


def robot_file(path: str | Path) -> Path:
    """A robot file as given, or a shipped model by its name (g1_23dof: robots/g1_mjcf/g1_23dof.xml)."""
    path = Path(path)
    shipped = ROBOTS_DIR / f"{path.name}.xml"
    if not path.exists() and path.suffix == "" and path.parent == Path(".") and shipped.is_file():
        return shipped
    return path


def load_spec(path: str | Path) -> mujoco.MjSpec:  # noqa: F821 - MuJoCo imported here, not by the runtime
    """Parse an MJCF file (or a shipped model by name) into an MjSpec; a one-line CmrError if it is missing
    or malformed."""
    try:
        import mujoco
    except ImportError:
        raise CmrError(f"robot file {path}: reading an MJCF needs MuJoCo (pip install mujoco)") from None
    path = robot_file(path)
    if path.is_dir():
        raise CmrError(f"robot file {path}: is a folder, expected an MJCF (.xml) file")
    if not path.is_file():
        raise CmrError(f"robot file not found: {path} (or a shipped model: {', '.join(shipped_models())})")
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as e:  # mujoco raises ValueError with a multi-line message
        raise CmrError(f"robot file {path}: {one_line(e)}") from None


def compile_robot(path: str | Path | None = None) -> mujoco.MjModel:  # noqa: F821
    """The robot file (the project's G1 when None) compiled: joint ranges and effort limits by name."""
    return load_spec(Path(path) if path else DEFAULT_ROBOT).compile()


CONTRACTS_DIR = _shipped("contracts", "examples/contracts", "holosoma_ppo_g1_29dof.toml")  # example contracts
TEACHER_CONTRACT = CONTRACTS_DIR / "holosoma_ppo_g1_29dof.toml"  # ../shared's blind Holosoma teacher, complete
