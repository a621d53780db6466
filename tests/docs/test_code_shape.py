"""The code's shape the guide asks for: no function over 80 lines, in the package, its tools, tests and
experiments (issue #52 found check_fields at 97)."""

from __future__ import annotations

import ast

from support import ROOT, SUITE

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


def test_contributing_says_the_suites_size(request):
    """CONTRIBUTING, the one place that says how many tests the default suite and the slow checks hold:
    checked against this run's collection when it collected the whole of tests/ (pytest's testpaths)."""
    import re

    default, slow, files = request.config.stash[SUITE]
    if files != set((ROOT / "tests").rglob("test_*.py")) or request.config.option.keyword:
        return  # a part of the suite: its collection says nothing of the whole
    text = (ROOT / "CONTRIBUTING.md").read_text()
    said = re.search(r"\): (\d+) tests in about", text), re.search(r"one\s+at a time \((\d+) tests", text)
    assert said[0] and said[1], "CONTRIBUTING's Tests section no longer says the counts"
    assert (int(said[0][1]), int(said[1][1])) == (default, slow), "CONTRIBUTING's counts are stale"
