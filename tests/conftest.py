"""Shared fixtures: paths to ../shared data (skipped when absent, a failure in CI) and tiny generated ONNX
policies; in CI (CI=true) what the suite must have is checked up front; and at the session's end no
process the tests started may outlive them."""

from __future__ import annotations

import os
import subprocess
import time
import uuid
from pathlib import Path

import pytest
from support import IN_CI, REFERENCE_G1, ROOT, SHARED, SUITE, TEACHER_ONNX, TEACHER_TOML, need

# every process this run starts inherits this mark (grandchildren reparented to init included), so the
# session's end can find the ones left running by reading /proc/*/environ
RUN_MARK = "CMR_TEST_RUN"
if "PYTEST_XDIST_WORKER" not in os.environ:  # the controller (or a run without workers): a fresh mark
    os.environ[RUN_MARK] = uuid.uuid4().hex


def _required() -> list[str]:
    """What CI must have for the suite to mean anything: the missing ones, each in a line."""
    import importlib.util
    import shutil

    dance = SHARED / "motion" / "ppo_g1_29dof_dancing.onnx"  # tests/evaluate/test_motion.py
    missing = [f"../shared/{p.relative_to(SHARED)}" for p in (TEACHER_ONNX, REFERENCE_G1, dance) if not p.is_file()]
    for mod in ("torch", "onnxscript", "cyclonedds", "unitree_sdk2py", "mcap", "playwright", "ray", "sklearn"):
        if importlib.util.find_spec(mod) is None:
            missing.append(f"python module {mod}")
    try:  # cmr-identify's optimizer: MuJoCo's sysid extra (mujoco[sysid]) must import
        from mujoco.sysid import optimize  # noqa: F401
    except Exception as e:  # noqa: BLE001 - any failure to import is the finding
        missing.append(f"mujoco.sysid does not import (mujoco[sysid]: {type(e).__name__}: {e})")
    try:  # the DDS stack must import, not only be installed (a broken install skipped 29 tests once)
        import unitree_sdk2py.idl.unitree_hg.msg.dds_  # noqa: F401
    except Exception as e:  # noqa: BLE001 - any failure to import is the finding
        missing.append(f"unitree_sdk2py's types do not import ({type(e).__name__}: {e})")
    if not any(shutil.which(c) for c in ("chromium", "chromium-browser", "google-chrome")):
        missing.append("Chromium (tools/install_chromium.sh)")
    for tool in ("Xvfb", "xdotool"):
        if not shutil.which(tool):
            missing.append(f"{tool} (tools/install_display.sh)")
    for venv, what in (("robot-peer", "the robot's DDS, cyclonedds 0.10.2 on Python 3.10"),
                       ("robot-py310", "cmr-deploy's runtime on Python 3.10")):
        if not (ROOT / ".venv" / venv / "bin" / "python").is_file():
            missing.append(f"{what} (tools/install_robot_peer.sh)")
    return missing


def pytest_configure(config):
    if IN_CI and not hasattr(config, "workerinput"):
        missing = _required()
        if missing:
            raise pytest.UsageError("CI=true but the suite's prerequisites are missing: " + "; ".join(missing))


@pytest.hookimpl(tryfirst=True)  # before -m deselects: the whole collection's default and slow counts
def pytest_collection_modifyitems(config, items):
    for i in items:  # the rehearsals' folders hold process tests only: marked by where they live
        if "rehearsals" in i.path.parts:
            i.add_marker(pytest.mark.process)
    slow = sum(1 for i in items if i.get_closest_marker("slow"))
    config.stash[SUITE] = (len(items) - slow, slow, {i.path for i in items})


def _own_process(args) -> bool:
    """Whether a Popen's command line runs this project's code: a cmr-* command, or arguments that name the
    package, a cmr-* command or a file of this checkout outside its virtual environments (a tool's script);
    the interpreter alone (Rerun's viewer, torch.compile's workers) and git, Xvfb, Chromium run their own."""
    argv = str(args).split() if isinstance(args, (str, os.PathLike)) else [str(a) for a in args]
    venvs = str(ROOT / ".venv")
    rest = [a for arg in argv[1:] for a in arg.split()]
    return (Path(argv[0]).name.startswith("cmr-") or any("cmr_deploy" in a or "cmr-" in a for a in rest)
            or any(a.startswith(str(ROOT)) and not a.startswith(venvs) for a in rest))


@pytest.fixture(autouse=True)
def _processes_are_marked(request, monkeypatch):
    """A test that starts the project's code as a process is marked `process` (the rehearsals: by their
    folder), so that in-process tests and process tests are told apart: one unmarked fails here."""
    if request.node.get_closest_marker("process"):
        return
    real = subprocess.Popen.__init__

    def guarded(self, args, *a, **k):
        if _own_process(args):
            raise AssertionError(f"{request.node.nodeid} starts a process: mark it @pytest.mark.process")
        real(self, args, *a, **k)

    monkeypatch.setattr(subprocess.Popen, "__init__", guarded)


_SKIPPED: list[str] = []


def pytest_runtest_logreport(report):
    if report.skipped and not hasattr(report, "wasxfail"):
        _SKIPPED.append(f"{report.nodeid}: {report.longrepr[2] if isinstance(report.longrepr, tuple) else ''}")


def _left_running(mark: str) -> list[tuple[int, str]]:
    """(pid, command line) of the processes other than this one whose environment carries `mark`."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            env = (d / "environ").read_bytes()
            if f"{RUN_MARK}={mark}".encode() not in env.split(b"\0"):
                continue
            if (d / "stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                continue  # a zombie: exited, only not yet reaped
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        out.append((int(d.name), cmd))
    return out


def pytest_sessionfinish(session, exitstatus):
    """Fail the run when a process the tests started is still running at its end (after a grace of a
    few seconds for ones that are exiting), naming each; then end them, so nothing outlives the run."""
    if hasattr(session.config, "workerinput") or not Path("/proc/self/environ").is_file():
        return  # an xdist worker (its own children are checked by the controller, after it ends)
    reporter = session.config.pluginmanager.get_plugin("terminalreporter")
    say = (lambda line: reporter.write_line(line, red=True)) if reporter else print
    if IN_CI and _SKIPPED:  # CI must run everything it collects
        for line in _SKIPPED:
            say(f"skipped in CI: {line}")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
    mark = os.environ[RUN_MARK]
    deadline = time.monotonic() + 5.0
    left = _left_running(mark)
    while left and time.monotonic() < deadline:  # xdist's workers and killed children take a moment to go
        time.sleep(0.2)
        left = _left_running(mark)
    if not left:
        return
    import signal

    for pid, cmd in left:
        say(f"process left running by the tests: pid {pid}: {cmd[:300]}")
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    session.exitstatus = pytest.ExitCode.TESTS_FAILED


@pytest.fixture
def teacher_onnx() -> Path:
    need(TEACHER_ONNX.is_file(), "../shared/teachers/ppo_g1_29dof.onnx is absent")
    return TEACHER_ONNX


@pytest.fixture
def reference_g1() -> Path:
    need(REFERENCE_G1.is_file(), "../shared/reference/g1/g1.xml is absent")
    return REFERENCE_G1


@pytest.fixture
def teacher_contract():
    from cmr_deploy.core import contract

    return contract.load_toml(TEACHER_TOML)
