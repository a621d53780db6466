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


def _imports(path, pkg_root) -> set[str]:
    """The package's modules a file imports anywhere in it (deferred imports inside functions too): a name
    taken from a package is its submodule where one exists, else the package's face (its __init__)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("cmr_deploy")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("cmr_deploy"):
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                is_module = (pkg_root / (sub.replace(".", "/") + ".py")).is_file()
                out.add(sub if is_module else node.module)
    return out


def test_no_two_modules_import_each_other():
    """CONTRIBUTING: the package has no import cycle, deferred imports counted (a circle farm-studio found
    twice: evaluate.motion and viewer_clip, study.motion_run and sim2sim_run). Packages' faces (their
    __init__, which import lazily by name) are left out, as farm-studio leaves them."""
    mods = {}
    for path in (ROOT / "cmr_deploy").rglob("*.py"):
        if path.name != "__init__.py":
            mods[".".join(path.relative_to(ROOT).with_suffix("").parts)] = path
    graph = {m: {d for d in _imports(p, ROOT) if d in mods and d != m} for m, p in mods.items()}
    state, stack, cycles = {}, [], []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    assert not cycles, [" -> ".join(c) for c in cycles]
