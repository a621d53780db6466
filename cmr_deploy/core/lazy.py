"""A wing's public names, imported from their modules on first use (PEP 562), so `import cmr_deploy.sim`
costs nothing and a wing's `__init__` can still name its API."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_api(package: str, table: dict[str, str]) -> Callable[[str], object]:
    """The module `__getattr__` of `package`: name -> getattr(import(package.module), name) for `table`."""

    def __getattr__(name: str) -> object:
        if name not in table:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{table[name]}"), name)

    return __getattr__
