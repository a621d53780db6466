"""The always-on log of a robot run: every LowState received (the log's own reader keeps them all), every
LowCmd sent, every height map taken from rt/heightmap, as their CDR bytes, each policy step's observation
and action (cmr/policy), and every state-machine change, in one MCAP file (Foxglove
and Rerun open MCAP). Timestamps are the monotonic clock's nanoseconds (log_time: receipt or send;
publish_time the same). The message channels carry their OMG IDL schema (unitree_hg's LowState_ /
LowCmd_, cmr_deploy's HeightMap_), so a viewer decodes them; events are JSON. Written to a temporary
name and renamed at the end: no half file under the name.

The 500 Hz loop only queues each message (a few microseconds); a writer thread encodes them and
compresses MCAP's chunks (about 1 MB, every half second at 500 Hz: some milliseconds of zstd that
stalled the control loop when it ran there, measured in tools/bench/bench_deploy.py)."""

from __future__ import annotations

import json
import os
import queue
import threading
import time
from pathlib import Path

import numpy as np
from mcap.writer import Writer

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
struct PolicyStep_ { uint32 tick; sequence<float> observation; sequence<float> action; };
}; }; };
"""
POLICY_TOPIC = "cmr/policy"  # each policy step: the LowState tick it acted on, its observation and action


def policy_step_cdr(tick: int, obs: np.ndarray, action: np.ndarray) -> bytes:
    """PolicyStep_ as CDR (little endian, encapsulation 0x0001): uint32 tick, then each sequence as its
    uint32 length and float32 values (every field 4-byte aligned: no padding)."""
    o, a = np.asarray(obs, "<f4").ravel(), np.asarray(action, "<f4").ravel()
    head = np.array([tick & 0xFFFFFFFF, o.size], "<u4").tobytes()
    return b"\x00\x01\x00\x00" + head + o.tobytes() + np.array([a.size], "<u4").tobytes() + a.tobytes()


def policy_step_from_cdr(data: bytes) -> tuple[int, np.ndarray, np.ndarray]:
    """(tick, observation, action) of a PolicyStep_'s CDR bytes."""
    tick, n = np.frombuffer(data, "<u4", 2, 4)
    obs = np.frombuffer(data, "<f4", int(n), 12)
    m = int(np.frombuffer(data, "<u4", 1, 12 + 4 * int(n))[0])
    return int(tick), obs.copy(), np.frombuffer(data, "<f4", m, 16 + 4 * int(n)).copy()


class RunLog:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        self._f = open(self.tmp, "wb")  # noqa: SIM115 - closed in close()
        self._w = Writer(self._f)
        self._w.start(profile="", library="cmr-deploy")
        s_state = self._w.register_schema("unitree_hg::msg::dds_::LowState_", "omgidl", IDL.encode())
        s_cmd = self._w.register_schema("unitree_hg::msg::dds_::LowCmd_", "omgidl", IDL.encode())
        s_ev = self._w.register_schema("event", "jsonschema", json.dumps({"type": "object"}).encode())
        self.state = self._w.register_channel("rt/lowstate", "cdr", s_state)
        self.cmd = self._w.register_channel("rt/lowcmd", "cdr", s_cmd)
        s_map = self._w.register_schema("cmr_deploy::msg::dds_::HeightMap_", "omgidl", IDL.encode())
        self.events = self._w.register_channel("events", "json", s_ev)
        self.map = self._w.register_channel("rt/heightmap", "cdr", s_map)
        s_pol = self._w.register_schema("cmr_deploy::msg::dds_::PolicyStep_", "omgidl", IDL.encode())
        self.policy = self._w.register_channel(POLICY_TOPIC, "cdr", s_pol)
        self.count = {"rt/lowstate": 0, "rt/lowcmd": 0, "rt/heightmap": 0, "events": 0, POLICY_TOPIC: 0}
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._drain, name="mcap-writer", daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        while (item := self._q.get()) is not None:
            if self._error is None:
                try:
                    self._w.add_message(item[0], log_time=item[2], data=item[1], publish_time=item[2])
                except BaseException as e:  # a full disk: keep draining, report at close
                    self._error = e

    def message(self, channel: int, data: bytes, t_ns: int) -> None:
        self._q.put((channel, data, t_ns))

    def lowstate(self, data: bytes, t_ns: int) -> None:
        self.message(self.state, data, t_ns)
        self.count["rt/lowstate"] += 1

    def lowcmd(self, data: bytes, t_ns: int) -> None:
        self.message(self.cmd, data, t_ns)
        self.count["rt/lowcmd"] += 1

    def heightmap(self, data: bytes, t_ns: int) -> None:
        self.message(self.map, data, t_ns)
        self.count["rt/heightmap"] += 1

    def policy_step(self, tick: int, obs: np.ndarray, action: np.ndarray) -> None:
        self.message(self.policy, policy_step_cdr(tick, obs, action), time.monotonic_ns())
        self.count[POLICY_TOPIC] += 1

    def event(self, t_ns: int | None = None, **fields) -> None:
        t = time.monotonic_ns() if t_ns is None else t_ns
        self.message(self.events, json.dumps({"t_ns": t, **fields}).encode(), t)
        self.count["events"] += 1

    def close(self) -> None:
        """Write what is queued, finish the file and give it its name (an error while writing: raised here)."""
        self._q.put(None)
        self._thread.join()
        if self._error is not None:
            self._f.close()
            os.unlink(self.tmp)
            raise self._error
        self._w.finish()
        self._f.close()
        os.replace(self.tmp, self.path)
