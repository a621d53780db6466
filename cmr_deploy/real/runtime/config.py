"""cmr-deploy's run as one record: every option of a robot run (`DeployConfig`) and the height map's source."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cmr_deploy.core.errors import CmrError
from cmr_deploy.real.runtime.state import FLAT, TOPIC


@dataclass
class DeployConfig:
    policy: Path | None
    contract: Path | None = None
    interface: str = "lo"
    domain: int = 1  # 1: a simulator on lo; a real G1: 0 on its network interface
    arm: bool = False
    wait_s: float = 5.0
    damping_s: float = 1.0
    ramp_s: float = 2.0
    hold_s: float = 1.0
    duration: float = 0.0  # s of policy with --arm (0: until stopped)
    commands: Path | None = None
    height_map: str | None = None  # "topic" (rt/heightmap), "flat" or "flat:PELVIS_HEIGHT_M"
    map_timeout_ms: float = 250.0  # "topic": a map older than this by receipt time in the policy state: damping
    watchdog_ms: float = 50.0
    margin: float = 0.05  # rad inside each joint's range
    slew: float = 50.0  # rad/s: largest target change rate
    kp_max_scale: float = 1.5  # gains bounded by this x the contract's (held motors: x the hold gains)
    fall_tilt: float = 1.0  # rad
    exit_damping_s: float = 1.0
    mode_machine: int | None = None  # accept this mode_machine besides the known ones
    remote_timeout_s: float = 1.0  # the sticks commanding motion from frames unchanged this long: damping
    release_motion_control: bool = False  # release the robot's own motion control if active (else refuse)
    service_timeout_s: float = 2.0  # s for the motion_switcher service's answer
    log: Path | None = None
    robot: Path | None = None  # the MJCF whose joint ranges bound the targets (default: the project's G1)
    excite: tuple[str, ...] | None = None  # joint groups: the excitation run (real.runtime.excite) instead of a policy



def height_map_source(text: str | None) -> tuple[str | None, float]:
    """--height-map's (kind, pelvis height m): None, "topic" or "flat[:PELVIS_HEIGHT]" (default 0.78 m)."""
    if text is None or text == TOPIC:
        return text, 0.78
    kind, _, height = text.partition(":")
    try:
        pelvis = float(height) if height else 0.78
    except ValueError:
        pelvis = float("nan")
    if kind != FLAT or not 0.1 <= pelvis <= 2.0:
        raise CmrError(f"--height-map {text}: expected topic, flat or flat:PELVIS_HEIGHT (m, 0.1-2)")
    return FLAT, pelvis
