"""The emulator's faults: `--fault KIND@START[+DURATION][:VALUE]`, each a kind active from START for DURATION
seconds (for good without one) with a VALUE where the kind takes one."""

from __future__ import annotations

import math
from dataclasses import dataclass

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError

FAULTS = ("drop", "delay", "duplicate", "crc", "short", "freeze_imu", "freeze_tick", "map_stop", "stop", "die",
          "remote_freeze", "hot", "motor_error", "tilt", "spin")  # fmt: skip


@dataclass(frozen=True)
class Fault:
    kind: str
    start: float  # s from start
    duration: float = math.inf  # s
    value: float = 0.0

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration

    @classmethod
    def parse(cls, text: str) -> Fault:
        """KIND@START[+DURATION][:VALUE], e.g. stop@5, drop@2+1:0.5, delay@3+2:40."""
        where = f"--fault {text}"
        kind, at, rest = text.partition("@")
        if kind not in FAULTS or not at:
            raise CmrError(f"{where}: expected KIND@START[+DURATION][:VALUE] with KIND one of {', '.join(FAULTS)}")
        rest, _, value = rest.partition(":")
        start, _, dur = rest.partition("+")
        try:
            f = cls(kind, float(start), float(dur) if dur else math.inf, float(value) if value else 0.0)
        except ValueError:
            raise CmrError(f"{where}: START, DURATION and VALUE must be numbers") from None
        checks.number(f"{where}: START", f.start, 0.0)
        checks.number(f"{where}: DURATION", f.duration if f.duration != math.inf else 1.0, 0.0, lo_open=True)
        if kind == "drop":
            checks.number(f"{where}: VALUE (fraction dropped)", f.value, 0.0, 1.0)
        if kind == "delay":
            checks.number(f"{where}: VALUE (ms)", f.value, 0.0, 5000.0)
        return f
