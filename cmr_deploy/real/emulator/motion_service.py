"""The G1's motion-control service as cmr-robot-sim plays it: the motion_switcher's CheckMode and
ReleaseMode (`real.dds.rpc`, the vendor's api ids and JSON), and what an active motion control does to
the robot here: it holds the stand pose with the hold gains (`core.g1`) and no LowCmd reaches the motors.
After ReleaseMode the robot's motors obey rt/lowcmd only (none yet: limp, on the gantry).

A G1 starts with its motion control active (its name here "ai", one of the vendor's mode names); the
remote's L2 + R2 or ReleaseMode releases it. On a robot the two controllers would fight for the motors;
here the service wins, and the LowCmd frames it overrode are counted, so a test sees any that were sent.
SelectMode and the rest of the vendor's API are not played: they answer API_NOT_IMPLEMENTED."""

from __future__ import annotations

import json

from cmr_deploy.real.dds.rpc import API_NOT_IMPLEMENTED
from cmr_deploy.real.runtime.motion_control import CHECK_MODE, RELEASE_MODE

ACTIVE_NAME = "ai"  # the mode a G1's motion control reports when active (the vendor's examples print it)


class MotionService:
    """The motion control's state: `name` ('' when released) and how many calls of each kind it answered."""

    def __init__(self, active: bool):
        self.name = ACTIVE_NAME if active else ""
        self.counts = {"check_mode": 0, "release_mode": 0}

    @property
    def active(self) -> bool:
        return bool(self.name)

    def handle(self, api_id: int, parameter: str) -> tuple[int, str]:
        """(status code, JSON data) for one request, as the vendor's service answers."""
        if api_id == CHECK_MODE:
            self.counts["check_mode"] += 1
            return 0, json.dumps({"form": "0", "name": self.name})
        if api_id == RELEASE_MODE:
            self.counts["release_mode"] += 1
            self.name = ""
            return 0, ""
        return API_NOT_IMPLEMENTED, ""
