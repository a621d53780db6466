"""What a wheel holds: every subpackage of cmr_deploy is listed in pyproject.toml's packages (an editable
install finds a missing one anyway, a wheel does not: cmr-verdict's package was missing from it once)."""

from __future__ import annotations

import tomllib

from support import ROOT


def test_every_subpackage_ships_in_the_wheel():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "cmr_deploy").rglob("__init__.py")}
    assert found - listed == set(), sorted(found - listed)
