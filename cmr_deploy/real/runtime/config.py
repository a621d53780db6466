"""cmr-deploy's run as one record: every option of a robot run (`DeployConfig`) and the height map's source."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.options import option
from cmr_deploy.real.runtime.state import FLAT, TOPIC

LOG = Path("cmr-deploy.mcap")  # the always-on log's default: in the directory the run starts in


@dataclass
class DeployConfig:
    """A robot run. The fields made by `option` are cmr-deploy's options (their flag, range and help here
    only: `cli.common.config_options`); the rest are the command's own (paths, choices) or fixed."""

    policy: Path | None
    contract: Path | None = None
    interface: str = option("lo", "Network interface to the robot (e.g. eth0).")
    domain: int = option(1, "DDS domain: 0 on a real G1, 1 for the emulator.", lo=0, hi=232)
    arm: bool = option(False, "Run the whole sequence unattended: damping, ramp, hold, policy (for rehearsals and "
                       "tests).")
    wait_s: float = option(5.0, "s to wait for the first LowState.", lo=0.0, hi=3600.0, lo_open=True, flag="--wait")
    damping_s: float = 1.0
    ramp_s: float = option(2.0, "s from the measured to the default pose (a motion clip: to its first frame).",
                           lo=0.1, hi=60.0, flag="--ramp")
    hold_s: float = option(1.0, "With --arm: s at the default pose (a clip: its first frame).", lo=0.0, hi=3600.0,
                           flag="--hold")
    duration: float = option(0.0, "With --arm: s of policy, then damping (0: until stopped); a motion clip: s of "
                             "the clip played (0: all of it), with or without --arm.", lo=0.0, hi=7 * 24 * 3600.0)
    clip_hold_s: float = option(1.0, "A motion clip: s the policy holds the clip's first frame before it plays.",
                                lo=0.0, hi=60.0, flag="--clip-hold")
    clip_end: str = option("hold", "A motion clip's end: hold (the policy tracks its last frame) or stand (a ramp "
                           "to the contract's default pose), for --clip-end-s, then damping.",
                           choices=("hold", "stand"))
    clip_end_s: float = option(2.0, "s of --clip-end before damping.", lo=0.0, hi=60.0)
    commands: Path | None = None
    height_map: str | None = None  # "topic" (rt/heightmap), "flat" or "flat:PELVIS_HEIGHT_M"
    map_timeout_ms: float = option(250.0, "With --height-map topic: no new map for this long in the policy state: "
                                   "damping.", lo=20.0, hi=5000.0, flag="--height-map-timeout-ms")
    watchdog_ms: float = option(50.0, "No new LowState tick for this long, or the loop stalled as long: damping.",
                                lo=4.0, hi=1000.0)
    margin: float = option(0.05, "Targets stay this far inside the ranges, rad.", lo=0.0, hi=0.5)
    slew: float = option(50.0, "Largest target change, rad/s (per elapsed second).", lo=0.1, hi=1000.0)
    kp_max_scale: float = 1.5  # gains bounded by this x the contract's (held motors: x the hold gains)
    fall_tilt: float = 1.0  # rad
    exit_damping_s: float = 1.0
    mode_machine: int | None = None  # accept this mode_machine besides the known ones
    remote_timeout_s: float = option(1.0, "In the policy, with the remote's sticks as the command: the sticks "
                                     "commanding motion from remote frames unchanged this long (s) means a remote "
                                     "that lost its link: damping.", lo=0.1, hi=10.0,
                                     flag="--remote-timeout")
    release_motion_control: bool = option(False, "If the robot's own motion control is active, release it "
                                          "(Unitree's motion_switcher ReleaseMode) before the first frame: the robot "
                                          "goes limp, so it must hang on its gantry. Without it an active one is "
                                          "refused.")
    service_timeout_s: float = 2.0  # s for the motion_switcher service's answer
    log: Path | None = LOG
    rt_priority: int = option(50, "SCHED_FIFO priority asked for the loop (0: do not ask); refused, a nice of -10; "
                              "refused, as it is (docs/robot.md: how to grant it).", lo=0, hi=99)
    cpu: int | None = None  # pin the loop to this CPU
    robot: Path | None = None  # the MJCF whose joint ranges bound the targets (default: the project's G1)
    excite: tuple[str, ...] | None = None  # joint groups: the excitation run (real.runtime.excite) instead of a policy
    motion: Path | None = None  # a mimic policy's clip: a motion CSV (policy.motion_file), and its rate
    motion_fps: float | None = None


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
