"""What cmr-deploy asks of the scheduler, and the one line it says about what it got, when FIFO is granted
and when it is refused (mocked: the tests run as root, where it is granted)."""

from __future__ import annotations

import os

import pytest

from cmr_deploy.core.errors import CmrError
from cmr_deploy.real.runtime import realtime


def refuse(*_a):
    raise PermissionError(1, "Operation not permitted")


def test_a_refused_fifo_falls_back_to_nice_in_one_line(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    got = []
    monkeypatch.setattr(os, "setpriority", lambda *a: got.append(a))
    line = realtime.request(50, None)
    assert "\n" not in line
    assert line.startswith("scheduling: SCHED_FIFO 50 refused (Operation not permitted; docs/robot.md")
    assert line.endswith(f"nice {realtime.NICE}") and got == [(os.PRIO_PROCESS, 0, realtime.NICE)]


def test_refused_fifo_and_nice_runs_as_it_is(monkeypatch):
    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    monkeypatch.setattr(os, "setpriority", refuse)
    line = realtime.request(50, None)
    assert "refused too" in line and "running as it is, SCHED_OTHER" in line and "\n" not in line


def test_granted_fifo_locks_memory_and_pins(monkeypatch):
    asked = []
    monkeypatch.setattr(os, "sched_setscheduler", lambda pid, pol, p: asked.append((pid, pol, p.sched_priority)))
    monkeypatch.setattr(realtime, "_lock_memory", lambda: "memory locked")
    monkeypatch.setattr(os, "sched_setaffinity", lambda pid, cpus: asked.append(("cpu", cpus)))
    cpu = min(os.sched_getaffinity(0))
    assert realtime.request(70, cpu) == f"scheduling: SCHED_FIFO 70, memory locked, pinned to cpu {cpu}"
    assert asked == [("cpu", {cpu}), (0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, 70)]
    assert realtime.request(0, None).startswith("scheduling as it is (--rt-priority 0)")


def test_memory_is_not_locked_under_a_finite_limit(monkeypatch):
    import resource

    monkeypatch.setattr(os, "geteuid", lambda: 1000)
    monkeypatch.setattr(resource, "getrlimit", lambda _r: (64 * 1024, 64 * 1024))
    assert realtime._lock_memory() == "memory not locked (RLIMIT_MEMLOCK 64 KiB)"


def test_a_cpu_it_may_not_run_on_is_one_line():
    with pytest.raises(CmrError, match=r"--cpu 4096: not a CPU this process may run on"):
        realtime.request(0, 4096)
