"""The run's log written by a process of its own: the loop's side never blocks (a full pipe drops, counts
and says so in the log), a full disk cuts the log but not the run and leaves it readable, and missing
LowState ticks are marked in the log."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cmr_deploy.real.dds import wire
from cmr_deploy.real.log import logread
from cmr_deploy.real.log.writer import RunLog

pytestmark = pytest.mark.process  # the log's writer is a process of its own (real.log.mcap_process)

STATE, CMD = wire.new_state(), wire.new_cmd()


def write(log: RunLog, n: int, t0: int = 0, gap_at: int | None = None) -> None:
    """n ticks of LowState (tick every 2 ms, `gap_at`: 20 ms missing there; joint readings as noisy as a
    robot's, which zstd does not shrink away) and LowCmd."""
    rng = np.random.default_rng(0)
    for k in range(n):
        STATE["tick"] = 2 * k + (20 if gap_at is not None and k >= gap_at else 0)
        STATE["motor_state"]["q"] = rng.normal(size=STATE["motor_state"]["q"].shape)
        log.lowstate(wire.STATE_LAYOUT.to_cdr(STATE), t0 + 2_000_000 * k)
        log.lowcmd(wire.CMD_LAYOUT.to_cdr(CMD), t0 + 2_000_000 * k + 1000)


def test_the_log_holds_every_message_and_marks_missing_ticks(tmp_path):
    log = RunLog(tmp_path / "run.mcap", block=True)
    write(log, 600, gap_at=300)
    log.event(kind="state", state="policy")
    report = log.close()
    assert report["complete"] and report["dropped"] == {} and report["lowstate_gaps"] == 1
    r = logread.read(tmp_path / "run.mcap")
    assert len(r.states) == len(r.cmds) == 600 and not r.truncated
    gap = [e for e in r.events if e["kind"] == "log_gap"]
    assert len(gap) == 1 and (gap[0]["after_tick"], gap[0]["tick"]) == (598, 620)
    assert not list(tmp_path.glob(".*.partial"))


def test_a_writer_that_falls_behind_costs_drops_counted_and_said_never_a_wait(tmp_path):
    log = RunLog(tmp_path / "run.mcap")
    os.kill(log._proc.pid, signal.SIGSTOP)  # the writer stalls (a slow disk): its pipe fills
    try:
        write(log, 2000)  # 4 s of the loop's messages: more than the pipe holds
    finally:
        os.kill(log._proc.pid, signal.SIGCONT)
    dropped = dict(log.dropped)
    time.sleep(0.5)
    write(log, 10, t0=10**10)  # the pipe takes messages again: the drops are said first
    report = log.close()
    assert dropped["rt/lowstate"] > 0 and dropped["rt/lowcmd"] > 0
    assert report["complete"] and report["dropped"]["rt/lowstate"] == dropped["rt/lowstate"]
    r = logread.read(tmp_path / "run.mcap")
    said = [e for e in r.events if e["kind"] == "log_dropped"]
    total = {k: sum(e["dropped"].get(k, 0) for e in said) for k in ("rt/lowstate", "rt/lowcmd")}
    assert total == {k: dropped[k] for k in total}  # every drop is in the log
    assert len(r.states) + dropped["rt/lowstate"] == 2010
    assert [e for e in r.events if e["kind"] == "log"][0]["dropped"]["rt/lowstate"] == dropped["rt/lowstate"]


FULL_DISK = """
import resource, sys, json
resource.setrlimit(resource.RLIMIT_FSIZE, (400_000, 400_000))  # a disk that fills after 400 kB
sys.path.insert(0, sys.argv[2])
from test_log_writer import write
from cmr_deploy.real.log.writer import RunLog
log = RunLog(sys.argv[1], block=True)
write(log, 3000)  # 6 s: some 10 MB before compression
print(json.dumps(log.close()))
"""


def test_a_full_disk_cuts_the_log_not_the_run_and_what_was_written_reads(tmp_path):
    path = tmp_path / "run.mcap"
    here = os.path.dirname(__file__)
    r = subprocess.run([sys.executable, "-c", FULL_DISK, str(path), here], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr  # the run's side went on to the end
    report = json.loads(r.stdout.strip().splitlines()[-1])
    assert not report["complete"] and "File too large" in report["error"], report
    assert path.is_file() and path.stat().st_size <= 400_000
    log = logread.read(path)
    assert log.truncated and len(log.states) > 100  # its whole chunks read
    assert (log.states["tick"][1:] - log.states["tick"][:-1] == 2).all()


def test_a_writer_that_dies_costs_the_rest_counted_never_an_error(tmp_path):
    log = RunLog(tmp_path / "run.mcap")
    write(log, 10)
    log._proc.kill()
    log._proc.wait()
    write(log, 100)
    report = log.close()
    assert not report["complete"] and report["dropped"]["rt/lowstate"] >= 90


def test_a_log_that_cannot_be_opened_is_one_line(tmp_path):
    import pytest

    from cmr_deploy.core.errors import CmrError

    (tmp_path / "a_file").write_text("")
    with pytest.raises(CmrError, match=r"--log .*run.mcap: the log's writer could not start"):
        RunLog(tmp_path / "a_file" / "run.mcap")  # its folder is a file (a missing folder is made)
    log = RunLog(tmp_path / "missing" / "run.mcap", block=True)
    assert log.close()["complete"] and (tmp_path / "missing" / "run.mcap").is_file()
