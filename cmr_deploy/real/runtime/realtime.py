"""The priority the loop asks for at start, as ros2_control's node and legged_control do: SCHED_FIFO at
`--rt-priority` for the loop's thread (and the DDS threads it starts after), its memory locked where the
limit allows (no page fault in a tick), `--cpu` pinning; refused, a negative nice; refused again, as it
is. What it got is one line, printed, in the summary and in the log.

On the robot's computer: docs/robot.md (an rtprio limit in /etc/security/limits.d, or CAP_SYS_NICE)."""

from __future__ import annotations

import os
import resource

from cmr_deploy.core.errors import CmrError

NICE = -10  # the fallback when FIFO is refused
MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>


def _lock_memory() -> str:
    """mlockall(MCL_CURRENT | MCL_FUTURE) where the limit allows (unlimited, or root's CAP_IPC_LOCK): with
    a finite limit a locked future allocation could fail mid-run, so none is attempted."""
    import ctypes
    import ctypes.util

    soft, _ = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    if soft != resource.RLIM_INFINITY and os.geteuid() != 0:
        return f"memory not locked (RLIMIT_MEMLOCK {soft // 1024} KiB)"
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) != 0:
        return f"memory not locked ({os.strerror(ctypes.get_errno())})"
    return "memory locked"


def _pin(cpu: int | None) -> str | None:
    if cpu is None:
        return None
    allowed = sorted(os.sched_getaffinity(0))
    if cpu not in allowed:
        raise CmrError(f"--cpu {cpu}: not a CPU this process may run on ({', '.join(map(str, allowed))})")
    os.sched_setaffinity(0, {cpu})
    return f"pinned to cpu {cpu}"


def request(priority: int, cpu: int | None) -> str:
    """Ask for real-time scheduling (priority 0: do not ask); the line saying what this thread got."""
    parts = [p for p in (_pin(cpu),) if p]
    if priority <= 0:
        return ", ".join(["scheduling as it is (--rt-priority 0): SCHED_OTHER, nice " + str(os.nice(0)), *parts])
    try:
        # reset on fork: threads started after (DDS's) inherit FIFO, processes (the log's writer) do not
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(priority))
        return ", ".join([f"scheduling: SCHED_FIFO {priority}", _lock_memory(), *parts])
    except OSError as e:
        refused = f"SCHED_FIFO {priority} refused ({e.strerror}; docs/robot.md says how to grant it)"
    try:
        os.setpriority(os.PRIO_PROCESS, 0, NICE)
        got = f"nice {NICE}"
    except OSError as e:
        got = f"nice {NICE} refused too ({e.strerror}): running as it is, SCHED_OTHER nice {os.nice(0)}"
    return ", ".join([f"scheduling: {refused}; {got}", *parts])
