"""The code's shape the guide asks for: no function over 80 lines, in the package, its tools, tests and
experiments (issue #52 found check_fields at 97)."""

from __future__ import annotations

import ast

from support import ROOT

MAX_LINES = 80


def test_no_function_is_over_80_lines():
    long = []
    for folder in ("cmr_deploy", "tools", "tests", "experiments"):
        for path in (ROOT / folder).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = node.end_lineno - node.lineno + 1
                    if n > MAX_LINES:
                        long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({n} lines)")
    assert not long, long
