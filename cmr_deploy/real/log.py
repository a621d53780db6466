"""The always-on log of a robot run: every LowState received and every LowCmd sent, as their CDR bytes,
and every state-machine change, in one MCAP file (Foxglove and Rerun open MCAP). Timestamps are the
monotonic clock's nanoseconds (log_time: receipt or send; publish_time the same). The two message
channels carry their OMG IDL schema (unitree_hg's LowState_ / LowCmd_), so a viewer decodes them;
events are JSON. Written to a temporary name and renamed at the end: no half file under the name."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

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
"""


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
        self.events = self._w.register_channel("events", "json", s_ev)
        self.count = {"rt/lowstate": 0, "rt/lowcmd": 0, "events": 0}

    def message(self, channel: int, data: bytes, t_ns: int) -> None:
        self._w.add_message(channel, log_time=t_ns, data=data, publish_time=t_ns)

    def lowstate(self, data: bytes, t_ns: int) -> None:
        self.message(self.state, data, t_ns)
        self.count["rt/lowstate"] += 1

    def lowcmd(self, data: bytes, t_ns: int) -> None:
        self.message(self.cmd, data, t_ns)
        self.count["rt/lowcmd"] += 1

    def event(self, **fields) -> None:
        t = time.monotonic_ns()
        self.message(self.events, json.dumps({"t_ns": t, **fields}).encode(), t)
        self.count["events"] += 1

    def close(self) -> None:
        self._w.finish()
        self._f.close()
        os.replace(self.tmp, self.path)
