"""The robot's own motion control, checked (and released when asked) before cmr-deploy sends any frame.

A G1 runs Unitree's motion-control service (sport mode, "ai" and the like); low-level commands fight it
unless it is released. Its state is asked of the motion_switcher service (the vendor SDK's
MotionSwitcherClient, over `rpc`): CheckMode (1001) answers {"form": ..., "name": ...}, name empty when
no motion control is active; ReleaseMode (1003) stops it, after which the robot's motors obey only
rt/lowcmd: a standing robot goes limp, so it must hang on its gantry. The vendor's examples release and
check again, once a second, until the name is empty; so does `ensure_released`, up to RELEASE_TRIES.
The same release from the remote: L2 + R2 (development mode)."""

from __future__ import annotations

import json
import time

from cmr_deploy.core.errors import CmrError

SERVICE = "motion_switcher"
CHECK_MODE, RELEASE_MODE = 1001, 1003  # the vendor's api ids (motion_switcher_api.py)
RELEASE_TRIES = 5  # ReleaseMode then CheckMode, RELEASE_PAUSE s apart, as the vendor's examples loop
RELEASE_PAUSE = 1.0
HOW = ("with the robot hanging on its gantry, release it from the remote (L2 + R2) or run again with "
       "--release-motion-control")


def check_mode(client, timeout: float) -> str:
    """The name of the robot's active motion control ('' when none), or a one-line refusal when the service
    does not answer or answers with an error."""
    from cmr_deploy.real.dds.rpc import API_TIMEOUT

    code, data = client.call(CHECK_MODE, {}, timeout)
    if code == API_TIMEOUT:
        raise CmrError(f"no answer from the robot's {SERVICE} service (rt/api/{SERVICE}) within {timeout:g} s: "
                       "cannot tell whether its own motion control is active, so no frame was sent (a G1 runs "
                       "the service; cmr-robot-sim plays it)")
    if code != 0:
        raise CmrError(f"the robot's {SERVICE} service answered CheckMode with error {code}: no frame was sent")
    try:
        name = json.loads(data or "{}").get("name", "")
    except (ValueError, AttributeError):
        raise CmrError(f"the robot's {SERVICE} service answered CheckMode with {str(data)[:60]!r}, "
                       "expected JSON with a name: no frame was sent") from None
    return str(name)


def ensure_released(client, release: bool, timeout: float, echo=print) -> str:
    """'' when no motion control is active (after releasing it if `release`); else a one-line refusal.
    Returns the name of the mode that was active at the start ('' if none)."""
    name = check_mode(client, timeout)
    if not name:
        echo(f"robot's motion control: none active ({SERVICE})")
        return ""
    if not release:
        raise CmrError(f"the robot's own motion control is active ({SERVICE} mode '{name}'): low-level commands "
                       f"would fight it; {HOW}; no frame was sent")
    echo(f"releasing the robot's motion control (mode '{name}'): the robot goes limp on its gantry")
    for _ in range(RELEASE_TRIES):
        code, _data = client.call(RELEASE_MODE, {}, timeout)
        if code == 0 and not check_mode(client, timeout):
            echo("robot's motion control released")
            return name
        time.sleep(RELEASE_PAUSE)
    raise CmrError(f"the robot's motion control (mode '{name}') is still active after {RELEASE_TRIES} "
                   f"ReleaseMode calls: release it from the remote (L2 + R2); no frame was sent")
