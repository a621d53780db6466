"""Every command block (```bash) in README.md and docs/*.md runs as written, or says in its first line why
it cannot run here (`# not run by CI: REASON`: a real robot, a display, an outside file, hours).

The blocks run in a sandbox that looks like a checkout (its export/, checkpoints/, results/ and tools/
are its own, so nothing is written into the repository; ../shared is the real one), with CMR_SMOKE=1:
episodes, durations and training iterations capped (`cmr_deploy/core/smoke.py`), the text untouched.
Each block is one bash script (set -e: every command must exit 0); its background jobs (`&`, the
emulator) are ended when it ends; `pip install` lines are the install .ci/run has done; every output a
command names (-o, --out, --metrics-out, --rrd) must exist afterwards. README's first block is
`.ci/run`'s: it runs there, as written, before the tests.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest
from support import ROOT, SHARED

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
NOTES = [ROOT / "CONTRIBUTING.md", ROOT / "checkpoints" / "README.md"]  # read for paths and links, no commands
NOT_RUN = "# not run by CI:"
OUTPUT_OPTIONS = ("-o", "--out", "--metrics-out", "--rrd", "--log")


def blocks() -> list[tuple[str, list[str]]]:
    """(id, lines) of every ```bash block, in file order."""
    out = []
    for doc in DOCS:
        text = doc.read_text()
        for k, m in enumerate(re.finditer(r"^```bash\n(.*?)^```$", text, re.S | re.M)):
            out.append((f"{doc.relative_to(ROOT).as_posix()}#{k}", m.group(1).splitlines()))
    return out


BLOCKS = blocks()
RUN_BY_CI = "README.md#0"  # the two install-and-run commands: .ci/run runs them as written


def commands(lines: list[str]) -> list[str]:
    """The block's commands, continuation lines joined, comments dropped."""
    joined = "\n".join(lines).replace("\\\n", " ")
    cmds = [c for c in (ln.split(" #")[0].strip() for ln in joined.splitlines()) if c and not c.startswith("#")]
    return [c for c in cmds if not c.startswith("pip install")]  # the install .ci/run has done


def outputs(cmd: str) -> list[str]:
    words = shlex.split(cmd.rstrip("&").strip())
    return [words[i + 1] for i, w in enumerate(words[:-1]) if w in OUTPUT_OPTIONS]


def test_every_block_runs_or_says_why_not():
    assert len(BLOCKS) >= 10
    for name, lines in BLOCKS:
        if name == RUN_BY_CI or not lines[0].startswith(NOT_RUN):
            continue
        reason = lines[0][len(NOT_RUN) :].strip()
        assert len(reason) > 10, f"{name}: say why it does not run here"
    ci = (ROOT / ".ci" / "run").read_text()
    assert "readme_cmd 1" in ci and "readme_cmd 2" in ci, ".ci/run must run README's two commands"


def make_sandbox(top: Path) -> Path:
    """A folder laid out like a checkout: read-only inputs linked file by file (so a command that writes
    export/x.onnx or results/ writes here), tools/ copied (scripts find their root from their path)."""
    work = top / "work"
    work.mkdir()
    for name in ("cmr_deploy", "robots", "examples", "tests", "docs", "README.md", "pyproject.toml"):
        (work / name).symlink_to(ROOT / name)
    for name in ("export", "checkpoints"):
        (work / name).mkdir()
        for f in (ROOT / name).iterdir():
            if f.is_file():
                (work / name / f.name).symlink_to(f)
    (work / "results").mkdir()
    shutil.copytree(ROOT / "tools", work / "tools")
    if SHARED.is_dir():
        (top / "shared").symlink_to(SHARED)
    return work


RUNNABLE = [(n, ls) for n, ls in BLOCKS if n != RUN_BY_CI and not ls[0].startswith(NOT_RUN)]


DOC_NAMES = list(dict.fromkeys(n.split("#")[0] for n, _ in RUNNABLE))


def inputs(cmd: str) -> list[str]:
    """The files a command reads that runs make (results, recordings, verdicts, logs): every word that names
    one and is not an output option's value."""
    words = shlex.split(cmd.rstrip("&").strip())
    made = set(outputs(cmd))
    return [w for w in words if w not in made and re.fullmatch(r"[\w./-]+\.(json|rrd|mcap|onnx)", w)]


def test_every_file_a_doc_command_reads_exists_or_an_earlier_command_wrote_it():
    """A user follows a page from its top: a results file, recording or export that a command reads was
    written by a command above it on the page (or ships in the repository), so the page's blocks chain."""
    missing = []
    for doc in DOC_NAMES:
        written: set[str] = set()
        for name, lines in RUNNABLE:
            if name.split("#")[0] != doc:
                continue
            for c in commands(lines):
                missing += [f"{name}: `{c}` reads {f}" for f in inputs(c)
                            if not any(f == w or f.startswith(w.rstrip("/") + "/") for w in written)
                            and not (ROOT / f).exists() and not f.startswith("../")]
                written.update(outputs(c))
    assert not missing, missing


@pytest.mark.process
@pytest.mark.slow
@pytest.mark.parametrize("doc", DOC_NAMES)
def test_doc_blocks_run_in_order(tmp_path, doc):
    """A page's runnable blocks, in the order a user meets them, in one sandbox: what a block writes, the
    next one reads."""
    sandbox = make_sandbox(tmp_path)
    env = {**os.environ, "CMR_SMOKE": "1", "PYTHONUNBUFFERED": "1"}
    stop_jobs = "trap 'status=$?; jobs -p | xargs -r kill 2>/dev/null || true; wait; exit $status' EXIT"
    for name, lines in [(n, ls) for n, ls in RUNNABLE if n.split("#")[0] == doc]:
        cmds = commands(lines)
        script = f"set -euo pipefail\n{stop_jobs}\n" + "\n".join(cmds) + "\n"
        r = subprocess.run(["bash", "-c", script], cwd=sandbox, env=env, capture_output=True, text=True,
                           timeout=900, stdin=subprocess.DEVNULL)
        assert r.returncode == 0, f"{name} failed ({r.returncode}):\n{script}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
        for c in cmds:
            for out in outputs(c):
                assert (sandbox / out).exists(), f"{name}: `{c}` did not write {out}"


def test_every_example_file_is_used_by_a_test_or_a_runnable_block():
    used = "\n".join(p.read_text() for p in (ROOT / "tests").rglob("*.py") if p.name != Path(__file__).name)
    used += "\n".join("\n".join(commands(ls)) for _, ls in RUNNABLE)
    files = [p for p in (ROOT / "examples").rglob("*") if p.is_file()]
    assert files
    unused = [p.relative_to(ROOT).as_posix() for p in files if p.name not in used]
    assert not unused, f"examples no test or runnable doc block uses: {unused}"


def test_every_repository_path_the_docs_name_exists():
    """tests/..., tools/..., docs/..., examples/..., experiments/... paths named in the docs, the
    experiments' READMEs and the package's docstrings exist (five pointed at tests/test_*.py files after
    the tests moved into wings)."""
    folders = "tests|tools|docs|examples|experiments|cmr_deploy"
    pattern = re.compile(rf"(?<![\w./-])((?:{folders})/[\w./-]+\.(?:py|sh|md|toml|json))\b")
    texts = [*DOCS, *NOTES, *(ROOT / "cmr_deploy").rglob("*.py")]
    texts += list((ROOT / "experiments").rglob("*.md"))
    missing = sorted({f"{t.relative_to(ROOT)}: {m}" for t in texts for m in pattern.findall(t.read_text())
                      if not (ROOT / m).exists()})
    assert not missing, missing


def _slug(heading: str) -> str:
    """GitHub's anchor for a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return s.replace(" ", "-")


def test_every_docs_link_resolves():
    """Every relative link of README.md, docs/*.md, CONTRIBUTING.md, checkpoints/README.md and the experiments' READMEs
    points at a file of the repository, and its #anchor (if any) at a heading of that file."""
    texts = [*DOCS, *NOTES, *(ROOT / "experiments").rglob("*.md")]
    link = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
    bad = []
    for doc in texts:
        text = re.sub(r"^```.*?^```", "", doc.read_text(), flags=re.S | re.M)  # links inside code are not links
        for target in link.findall(text):
            if re.match(r"[a-z]+:", target):  # http:, https:, mailto:
                continue
            path, _, anchor = target.partition("#")
            dest = (doc.parent / path).resolve() if path else doc
            if not dest.exists():
                bad.append(f"{doc.relative_to(ROOT)}: {target} (no such file)")
                continue
            if anchor and dest.suffix == ".md":
                heads = {_slug(h) for h in re.findall(r"^#+\s+(.*)$", dest.read_text(), re.M)}
                if anchor not in heads:
                    bad.append(f"{doc.relative_to(ROOT)}: {target} (no heading #{anchor})")
    assert not bad, bad
