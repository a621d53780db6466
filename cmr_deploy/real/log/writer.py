"""The always-on log of a robot run: every LowState received (the log's own reader keeps them all), every
LowCmd sent, every height map taken from rt/heightmap, as their CDR bytes, each policy step's observation
and action (cmr/policy), and every state-machine change, in one MCAP file (Foxglove and Rerun open MCAP).
Timestamps are the monotonic clock's nanoseconds (log_time: receipt or send; publish_time the same). The
message channels carry their OMG IDL schema (unitree_hg's LowState_ / LowCmd_, cmr_deploy's HeightMap_),
so a viewer decodes them; events are JSON.

The log never holds the loop: the MCAP is encoded, compressed and written by a process of its own
(`real.log.mcap_process`, started before the loop asks for real-time priority), fed through a pipe of
PIPE_BYTES that the loop writes without blocking (a frame of a few hundred bytes: one system call, no
interpreter lock shared with zstd). A full pipe drops the message: counted per topic, and said in the
log by a `log_dropped` event once the pipe takes messages again, and in the summary. The writer process
says in the log where LowState is missing (`log_gap`: ticks the log never got, wherever they were lost).
A full disk ends the writing, not the run: the log keeps what was written (readable up to its last whole
chunk) and the summary says so. The file is written under a temporary name and renamed when the writer
ends, whole or cut.
"""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from cmr_deploy.core.errors import CmrError

IDL = """module unitree_hg { module msg { module dds_ {
struct IMUState_ { float quaternion[4]; float gyroscope[3]; float accelerometer[3]; float rpy[3]; int16 temperature; };
struct MotorState_ { uint8 mode; float q; float dq; float ddq; float tau_est; int16 temperature[2]; float vol;
  uint32 sensor[2]; uint32 motorstate; uint32 reserve[4]; };
struct MotorCmd_ { uint8 mode; float q; float dq; float tau; float kp; float kd; uint32 reserve; };
struct LowState_ { uint32 version[2]; uint8 mode_pr; uint8 mode_machine; uint32 tick; IMUState_ imu_state;
  MotorState_ motor_state[35]; uint8 wireless_remote[40]; uint32 reserve[4]; uint32 crc; };
struct LowCmd_ { uint8 mode_pr; uint8 mode_machine; MotorCmd_ motor_cmd[35]; uint32 reserve[4]; uint32 crc; };
}; }; };
module cmr_deploy { module msg { module dds_ {
struct HeightMap_ { uint32 tick; float spacing; uint16 rows; uint16 cols; sequence<float> heights; };
struct PolicyStep_ { uint32 tick; int32 frame; sequence<float> observation; sequence<float> action; };
}; }; };
"""
# each policy step: the LowState tick it acted on, the motion clip's frame it asked for (-1: no clip), its
# observation and action
POLICY_TOPIC = "cmr/policy"


STEP_HEAD = struct.Struct("<4sIiI")  # PolicyStep_'s CDR head: encapsulation, tick, frame, observation length
COUNT = struct.Struct("<I")  # a sequence's length


def policy_step_cdr(tick: int, obs: np.ndarray, action: np.ndarray, frame: int = -1) -> bytes:
    """PolicyStep_ as CDR (little endian, encapsulation 0x0001): uint32 tick, int32 frame, then each sequence
    as its uint32 length and float32 values (every field 4-byte aligned: no padding)."""
    o, a = np.asarray(obs, "<f4").ravel(), np.asarray(action, "<f4").ravel()
    head = STEP_HEAD.pack(b"\x00\x01\x00\x00", tick & 0xFFFFFFFF, frame, o.size)
    return head + o.tobytes() + COUNT.pack(a.size) + a.tobytes()


def policy_step_from_cdr(data: bytes) -> tuple[int, int, np.ndarray, np.ndarray]:
    """(tick, frame, observation, action) of a PolicyStep_'s CDR bytes."""
    _, tick, frame, n = STEP_HEAD.unpack_from(data)
    obs = np.frombuffer(data, "<f4", n, STEP_HEAD.size)
    (m,) = COUNT.unpack_from(data, STEP_HEAD.size + 4 * n)
    return tick, frame, obs.copy(), np.frombuffer(data, "<f4", m, STEP_HEAD.size + 4 * n + COUNT.size).copy()


TOPICS = ("rt/lowstate", "rt/lowcmd", "events", "rt/heightmap", POLICY_TOPIC)  # a frame's channel: its index here
SCHEMAS = ("unitree_hg::msg::dds_::LowState_", "unitree_hg::msg::dds_::LowCmd_", "event",
           "cmr_deploy::msg::dds_::HeightMap_", "cmr_deploy::msg::dds_::PolicyStep_")
HEADER = struct.Struct("<BIq")  # a frame on the pipe: channel index, payload bytes, t_ns; then the payload
PIPE_BYTES = 1 << 20  # the pipe's capacity asked for (Linux's default pipe-max-size): about 1 s at 500 Hz
F_SETPIPE_SZ = 1031  # <fcntl.h>
CLOSE_S = 30.0  # s the writer process may take to finish the file once the run ends


class RunLog:
    """The loop's side of the log: each message framed onto the writer process's pipe. `block`: wait for
    room instead of dropping (an in-process rehearsal on a simulated clock, which must lose nothing)."""

    def __init__(self, path: str | Path, block: bool = False):
        import fcntl

        self.path = Path(path)
        r, w = os.pipe()
        try:
            fcntl.fcntl(w, F_SETPIPE_SZ, PIPE_BYTES)
        except OSError:  # above /proc/sys/fs/pipe-max-size: the default 64 KiB
            pass
        self._proc = subprocess.Popen([sys.executable, "-m", "cmr_deploy.real.log.mcap_process", str(self.path)],
                                      stdin=r, stdout=subprocess.PIPE, text=True)
        os.close(r)
        ready = self._proc.stdout.readline()  # the file is open (or the reason it is not): before any frame
        if not ready.startswith("ready"):
            self._proc.wait()
            os.close(w)
            raise CmrError(f"--log {self.path}: the log's writer could not start ({ready.strip() or 'no answer'})")
        os.set_blocking(w, block)
        self._fd: int | None = w
        self.count = dict.fromkeys(TOPICS, 0)
        self.dropped = dict.fromkeys(TOPICS, 0)
        self._since: dict[str, int] = {}  # drops not yet said in the log

    def _write(self, frame: bytes) -> bool:
        if self._fd is None:
            return False
        try:
            n = os.write(self._fd, frame)
        except BlockingIOError:
            return False
        except OSError:  # the writer process is gone: the rest is dropped, and counted
            os.close(self._fd)
            self._fd = None
            return False
        if n < len(frame):  # a frame over PIPE_BUF cut short: the stream needs its rest
            os.set_blocking(self._fd, True)
            os.write(self._fd, frame[n:])
            os.set_blocking(self._fd, False)
        return True

    def message(self, channel: int, data: bytes, t_ns: int) -> None:
        topic = TOPICS[channel]
        if self._since:  # the drops since the last notice, said first (kept for later if the pipe is still full)
            note = json.dumps({"t_ns": t_ns, "kind": "log_dropped", "dropped": self._since,
                               "why": "the log's writer fell behind"}).encode()
            if not self._write(HEADER.pack(2, len(note), t_ns) + note):
                self._count_drop(topic)
                return
            self._since = {}
        if self._write(HEADER.pack(channel, len(data), t_ns) + data):
            self.count[topic] += 1
        else:
            self._count_drop(topic)

    def _count_drop(self, topic: str) -> None:
        self.dropped[topic] += 1
        self._since[topic] = self._since.get(topic, 0) + 1

    def lowstate(self, data: bytes, t_ns: int) -> None:
        self.message(0, data, t_ns)

    def lowcmd(self, data: bytes, t_ns: int) -> None:
        self.message(1, data, t_ns)

    def heightmap(self, data: bytes, t_ns: int) -> None:
        self.message(3, data, t_ns)

    def policy_step(self, tick: int, obs: np.ndarray, action: np.ndarray, frame: int = -1) -> None:
        self.message(4, policy_step_cdr(tick, obs, action, frame), time.monotonic_ns())

    def event(self, t_ns: int | None = None, **fields) -> None:
        t = time.monotonic_ns() if t_ns is None else t_ns
        self.message(2, json.dumps({"t_ns": t, **fields}).encode(), t)

    def close(self) -> dict:
        """The drop counts said, the pipe closed, the writer's report: {"complete": bool, "error": str or
        None, "written": messages in the file, "dropped": per topic}."""
        if self._fd is not None:
            os.set_blocking(self._fd, True)
            self.event(kind="log", sent=self.count, dropped=self.dropped)
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        try:
            out, _ = self._proc.communicate(timeout=CLOSE_S)
            report = json.loads(out.strip().splitlines()[-1])
        except (subprocess.TimeoutExpired, ValueError, IndexError):
            self._proc.kill()
            self._proc.wait()
            report = {"complete": False, "error": f"the log's writer ended without a report ({self._proc.returncode})",
                      "written": None}
        return {**report, "dropped": {k: v for k, v in self.dropped.items() if v}}
