"""What every results file records about where its numbers came from: library versions, the source
commit, the robot file (by name and sha256, never a folder of this machine)."""

from __future__ import annotations

import functools
import platform
import subprocess
import sys
from pathlib import Path

import numpy as np

from cmr_deploy import __version__
from cmr_deploy.core.fileio import sha256_file
from cmr_deploy.core.portable import portable_path
from cmr_deploy.core.robot_file import robot_file
from cmr_deploy.sim.mjcf import DEFAULT_ROBOT


def git_commit() -> str | None:
    """The commit of the source tree this package runs from, when it is a git checkout."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True, text=True, timeout=5
        )
        if out.returncode != 0:
            return None
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, str]:
    """Versions of the libraries that decide the numbers."""
    import mujoco
    import onnxruntime

    return {
        "cmr_deploy": __version__,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "mujoco": mujoco.__version__,
        "onnxruntime": onnxruntime.__version__,
        "platform": platform.platform(),
    }


PINNED = ("mujoco", "onnxruntime")  # the libraries pyproject.toml pins (they decide the numbers)


def unpinned() -> list[str]:
    """'NAME installed X, pinned Y' for each pinned library whose installed version is not cmr-deploy's pin
    (read from the installed package's own requirements; none when it is not installed as a package)."""
    return list(_unpinned())


@functools.cache
def _unpinned() -> tuple[str, ...]:  # once per process: every results file records it
    import re
    from importlib import metadata

    try:
        reqs = metadata.requires("cmr-deploy") or []
    except metadata.PackageNotFoundError:
        return ()
    have = versions()
    out = []
    for r in reqs:
        m = re.fullmatch(r"\s*([A-Za-z0-9_.-]+)\s*==\s*([^\s;]+)\s*", r)
        if m and m[1] in PINNED and have.get(m[1]) != m[2]:
            out.append(f"{m[1]} installed {have.get(m[1])}, pinned {m[2]}")
    return tuple(out)


def contract_source(path: str | Path | None) -> dict:
    """Where a run's contract came from, apart from its content: the --contract file (repository-relative
    or bare name) and what it is (a TOML contract or a framework's deploy config), else the ONNX metadata."""
    if not path:
        return {"file": None, "kind": "ONNX metadata"}
    from cmr_deploy.core.frameworks.source import build_contract_table

    return {"file": portable_path(path), "kind": build_contract_table(path).framework}


def contract_file(prov: dict) -> str | None:
    """The --contract file a results file's runs were made with (None: the policies' ONNX metadata).
    Files written before `contract_source` existed: a campaign recorded the file as `contract`, a single
    run the contract's content there (then no file is known)."""
    if "contract_source" in prov:
        return prov["contract_source"]["file"]
    old = prov.get("contract")
    return old if isinstance(old, str) else None


def robot_provenance(robot: str | Path | None) -> dict:
    """The robot file as results record it: the default robot by its name in the package, another by
    its repository-relative path or bare name (no path of this machine); with its sha256."""
    path = robot_file(robot) if robot else DEFAULT_ROBOT
    default = path.resolve() == DEFAULT_ROBOT.resolve()
    shown = f"cmr_deploy default ({DEFAULT_ROBOT.name})" if default else portable_path(path)
    return {"file": shown, "sha256": sha256_file(path)}
