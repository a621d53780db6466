"""YAML files the frameworks write, read as untrusted input: PyYAML's safe loader, plus the two Python
tags their dumps carry as plain data (`!!python/tuple`, and `!!python/object/apply:builtins.slice`,
which unitree_rl_lab's deploy.yaml writes for `joint_ids` when an action covers every joint). Any
other Python tag is refused: it would construct objects."""

from __future__ import annotations

from typing import Any

import yaml

from cmr_deploy.core.errors import CmrError, one_line

ALL = "all"  # what a slice(None, None, None) stands for: every joint


class _Loader(yaml.SafeLoader):
    """SafeLoader with the frameworks' two harmless Python tags."""


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> list:
    return loader.construct_sequence(node)


def _slice(loader: yaml.SafeLoader, node: yaml.Node) -> str:
    args = loader.construct_sequence(node)
    if args not in ([], [None, None, None], [None, None], [None]):
        raise yaml.constructor.ConstructorError(
            None, None, f"slice{tuple(args)} is not the whole range", node.start_mark
        )
    return ALL


_Loader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)
_Loader.add_constructor("tag:yaml.org,2002:python/object/apply:builtins.slice", _slice)


def load_yaml(text: str, where: str) -> Any:
    """The data of a YAML document; one-line errors for bad YAML and for tags that build objects."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader with two data-only tags
    except yaml.YAMLError as e:
        raise CmrError(f"{where}: not valid YAML, or a tag that builds objects ({one_line(e, 160)})") from None
