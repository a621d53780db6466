"""A cmr-deploy log (`real.log.writer.RunLog`'s MCAP) read back as arrays: every LowState and LowCmd decoded with the
wire's layouts, the events as dicts. Logs are untrusted input: not an MCAP, a truncated file, channels
that are not unitree_hg's LowState_ / LowCmd_, frames of another size: one line naming the problem.

Times are s on the monotonic clock the run logged with (LowState: receipt, and `Frames.tick_t` from
its tick; LowCmd: send; events: when they happened). Arrays are per frame x motor, motor order
(`core.g1`), the G1's 29 motors.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire

N = len(G1_MOTORS)
STATE_SCHEMA, CMD_SCHEMA = "unitree_hg::msg::dds_::LowState_", "unitree_hg::msg::dds_::LowCmd_"


@dataclass
class Frames:
    """LowState: t, tick, q, dq, tau (tau_est), quat (w, x, y, z pelvis to world), gyro (rad/s pelvis frame),
    mode_machine. LowCmd: t, q, dq, kp, kd, tau, mode."""

    t: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)

    def __getitem__(self, k: str) -> np.ndarray:
        return self.fields[k]

    def __len__(self) -> int:
        return self.t.size

    @cached_property
    def tick_t(self) -> np.ndarray:
        """LowState: each frame's time (s, the log's clock) from its tick (the robot's ms counter) rather
        than its receipt, which jitters with the transport and the runtime's polling: t = tick / 1000 +
        offset, the offset a line through each second's earliest receipt (the fastest transport; the line
        takes the two clocks' drift)."""
        tick = self["tick"].astype(np.int64)
        tk = (tick[0] + np.concatenate([[0], np.cumsum(np.diff(tick) % 2**32)])) / 1000.0  # s, unwrapped at 2^32 ms
        gap, second = self.t - tk, np.floor(tk - tk[0]).astype(int)
        low = np.array([[tk[second == b].mean(), gap[second == b].min()] for b in np.unique(second)])
        line = np.polyfit(low[:, 0], low[:, 1], 1) if len(low) > 1 else np.array([0.0, low[0, 1]])
        return tk + np.polyval(line, tk)


@dataclass
class RunLogData:
    path: Path
    states: Frames
    cmds: Frames
    events: list[dict]
    truncated: bool = False  # the file ends inside a record (its writing stopped: a full disk)

    def segments(self, kind: str) -> list[dict]:
        """The events of one kind in time order, each with its time t (s)."""
        return [dict(e, t=e["t_ns"] / 1e9) for e in self.events if e.get("kind") == kind]


def read(path: str | Path) -> RunLogData:
    """Decode a cmr-deploy MCAP log; one line for anything that is not one."""
    from mcap.exceptions import EndOfFile

    path = Path(path)
    where = f"log {path.name}"
    if not path.is_file():
        raise CmrError(f"{where}: not found")
    with open(path, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            raise CmrError(f"{where}: not an MCAP file (no MCAP magic at its start)")
    raw: dict[str, list] = {"rt/lowstate": [], "rt/lowcmd": []}
    events: list[dict] = []
    sizes = {"rt/lowstate": wire.STATE_LAYOUT, "rt/lowcmd": wire.CMD_LAYOUT}
    schemas = {"rt/lowstate": STATE_SCHEMA, "rt/lowcmd": CMD_SCHEMA}
    truncated = False
    try:
        with open(path, "rb") as f:
            for schema, channel, msg in _messages(f):
                topic = channel.topic
                if topic in raw:
                    if schema is None or schema.name != schemas[topic]:
                        found = schema.name if schema else "none"
                        raise CmrError(f"{where}: channel {topic} carries {found}, expected {schemas[topic]} "
                                       "(a G1 29-DOF's unitree_hg messages)")
                    raw[topic].append((msg.log_time, msg.data))
                elif topic == "events":
                    events.append(json.loads(msg.data))
    except CmrError:
        raise
    except EndOfFile:  # cut: a run whose disk filled (the writer's report said so); what precedes is whole
        truncated = True
    except Exception as e:  # mcap raises its own errors for a corrupt file
        raise CmrError(f"{where}: unreadable MCAP ({type(e).__name__}: {one_line(e)}): truncated or corrupt") from None
    for topic in raw:
        if not raw[topic]:
            raise CmrError(f"{where}: no {topic} messages (not a cmr-deploy log of a robot run)")
    states, cmds = (_decode(raw[t], sizes[t], t, where) for t in ("rt/lowstate", "rt/lowcmd"))
    return RunLogData(path, _state_frames(states), _cmd_frames(cmds), sorted(events, key=lambda e: e.get("t_ns", 0)),
                      truncated)


def _messages(f):
    """The file's messages in file order, read linearly (MCAP's non-seeking reader): a log cut by a full
    disk has no summary to seek by, and its whole chunks still read."""
    from mcap.reader import NonSeekingReader

    return NonSeekingReader(f).iter_messages(log_time_order=False)


def _decode(items: list, layout, topic: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    items.sort(key=lambda x: x[0])
    size = 4 + layout.cdr_len
    bad = [len(d) for _, d in items if len(d) != size]
    if bad:
        raise CmrError(f"{where}: {topic} frames of {bad[0]} bytes, unitree_hg's {layout.name} is {size}: "
                       "a robot with another motor table, or a cut frame")
    recs = np.empty(len(items), layout.dtype)
    for i, (_, d) in enumerate(items):
        recs[i] = layout.from_cdr(d)
    return np.array([t for t, _ in items], float) / 1e9, recs


def _state_frames(sr: tuple[np.ndarray, np.ndarray]) -> Frames:
    t, r = sr
    ms, imu = r["motor_state"], r["imu_state"]
    f = {"tick": r["tick"].astype(np.int64), "mode_machine": r["mode_machine"].astype(int),
         "q": ms["q"][:, :N].astype(float), "dq": ms["dq"][:, :N].astype(float),
         "tau": ms["tau_est"][:, :N].astype(float),
         "quat": imu["quaternion"].astype(float), "gyro": imu["gyroscope"].astype(float)}
    return Frames(t, f)


def _cmd_frames(cr: tuple[np.ndarray, np.ndarray]) -> Frames:
    t, r = cr
    mc = r["motor_cmd"]
    return Frames(t, {k: mc[k][:, :N].astype(float) for k in ("q", "dq", "kp", "kd", "tau")}
                  | {"mode": mc["mode"].astype(int), "mode_machine": r["mode_machine"].astype(int)})
