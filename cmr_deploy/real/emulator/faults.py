"""The emulator's faults, one registry: `--fault KIND@START[+DURATION][:VALUE]`, each a kind active from
START for DURATION seconds (for good without one) with a VALUE where the kind takes one.

KINDS holds every kind, its one-line description and its VALUE's default; the emulator's checks name the
kinds by this module's constants (DROP, STOP, ...), and the texts that list them are made from KINDS:
cmr-robot-sim's --fault help (`help_text`) and the list in docs/robot.md (`listing`, which a test finds
there). The wire's faults count from the first LowCmd the emulator accepts (the controller's start), so a
rehearsal's faults land in the same state of cmr-deploy however long either process took to start; the
robot's health report's (`health`) from the emulator's start: a robot can be hot or lying before any
controller speaks to it."""

from __future__ import annotations

import math
from dataclasses import dataclass

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError

DROP, DELAY, DUPLICATE, CRC, SHORT = "drop", "delay", "duplicate", "crc", "short"
FREEZE_IMU, FREEZE_TICK, MAP_STOP, STOP, DIE = "freeze_imu", "freeze_tick", "map_stop", "stop", "die"
REMOTE_FREEZE = "remote_freeze"
HOT, MOTOR_ERROR, TILT, SPIN = "hot", "motor_error", "tilt", "spin"
HEALTH_MOTOR = "left_knee_joint"  # the motor the health faults hot and motor_error report on


@dataclass(frozen=True)
class Kind:
    """A fault kind: its name (--fault's KIND), what it does (one line), and for the robot's health report's
    kinds (`health`) the VALUE taken when none is given, written as `shown` says (else as a number)."""

    name: str
    about: str
    health: bool = False
    default: float | None = None
    shown: str | None = None  # the default as the docs write it: the number first, then what it means

    def describe(self) -> str:
        """`name (about[, default D])`: the kind as the docs list it."""
        default = "" if self.default is None else f", default {self.shown or format(self.default, 'g')}"
        return f"{self.name} ({self.about}{default})"


KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind(DROP, "a fraction VALUE of LowState frames not sent"),
    Kind(DELAY, "LowState frames sent VALUE ms late"),
    Kind(DUPLICATE, "each LowState frame sent twice"),
    Kind(CRC, "LowState sent with a wrong CRC"),
    Kind(SHORT, "LowState frames cut to half their length: Cyclone DDS drops them on receipt"),
    Kind(FREEZE_IMU, "the IMU stops changing"),
    Kind(FREEZE_TICK, "LowState keeps coming with its tick stuck"),
    Kind(MAP_STOP, "no rt/heightmap from then on"),
    Kind(STOP, "no LowState from then on"),
    Kind(DIE, "the process exits"),
    Kind(REMOTE_FREEZE, "the remote's frame stops changing, as a remote that lost its link repeats its last"),
    Kind(HOT, "the left knee motor's winding sensor at VALUE C", health=True, default=130),
    Kind(MOTOR_ERROR, "the left knee motor's motorstate bits VALUE", health=True, default=0x200,
         shown="0x200: winding overheating"),
    Kind(TILT, "the IMU's quaternion rolled VALUE rad", health=True, default=1.5,
         shown="1.5: a robot lying on its side as the IMU reports it"),
    Kind(SPIN, "the gyroscope VALUE rad/s more about z", health=True, default=12),
)}
FAULTS = tuple(KINDS)  # every kind's name, in the registry's order
HEALTH = tuple(k for k, v in KINDS.items() if v.health)  # the robot's health report's, from the emulator's start


def help_text() -> str:
    """cmr-robot-sim's --fault help: the kinds' names, the wire's then the health report's."""
    wire = ", ".join(k for k in FAULTS if k not in HEALTH)
    return (f"KIND@START[+DURATION][:VALUE]: {wire} (START s from the first LowCmd); {', '.join(HEALTH)} (the "
            "robot's health report, START s from the emulator's start). Repeatable; docs/robot.md says what each "
            "does.")


def listing() -> str:
    """Every kind with what it does, on one line: the list docs/robot.md gives (a test finds it there)."""
    wire = ", ".join(KINDS[k].describe() for k in FAULTS if k not in HEALTH)
    health = ", ".join(KINDS[k].describe() for k in HEALTH)
    return f"on the wire: {wire}; in the robot's health report, from the emulator's start: {health}."


@dataclass(frozen=True)
class Fault:
    kind: str
    start: float  # s from start
    duration: float = math.inf  # s
    value: float = 0.0

    def active(self, t: float) -> bool:
        return self.start <= t < self.start + self.duration

    @property
    def health(self) -> bool:
        """A fault of the robot's health report: counted from the emulator's start."""
        return KINDS[self.kind].health

    def amount(self) -> float:
        """VALUE, or the kind's default where none was given (0 and no default: 0)."""
        return self.value or (KINDS[self.kind].default or 0.0)

    @classmethod
    def parse(cls, text: str) -> Fault:
        """KIND@START[+DURATION][:VALUE], e.g. stop@5, drop@2+1:0.5, delay@3+2:40."""
        where = f"--fault {text}"
        kind, at, rest = text.partition("@")
        if kind not in KINDS or not at:
            raise CmrError(f"{where}: expected KIND@START[+DURATION][:VALUE] with KIND one of {', '.join(FAULTS)}")
        rest, _, value = rest.partition(":")
        start, _, dur = rest.partition("+")
        try:
            f = cls(kind, float(start), float(dur) if dur else math.inf, float(value) if value else 0.0)
        except ValueError:
            raise CmrError(f"{where}: START, DURATION and VALUE must be numbers") from None
        checks.number(f"{where}: START", f.start, 0.0)
        checks.number(f"{where}: DURATION", f.duration if f.duration != math.inf else 1.0, 0.0, lo_open=True)
        if kind == DROP:
            checks.number(f"{where}: VALUE (fraction dropped)", f.value, 0.0, 1.0)
        if kind == DELAY:
            checks.number(f"{where}: VALUE (ms)", f.value, 0.0, 5000.0)
        return f
