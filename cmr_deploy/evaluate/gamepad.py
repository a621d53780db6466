"""A gamepad for the windows (`cmr-sim2sim --viewer`, `cmr-robot-sim --viewer`), read from Linux's joystick
device (/dev/input/jsN: the kernel's joystick API, linux/joystick.h: 8-byte events, time ms u32, value
s16, type u8 (1 button, 2 axis, 0x80 the initial state), number u8), non-blocking, so no library and no
window focus are needed. Layout (LAYOUT, BUTTONS): the xpad driver's for an Xbox-style pad, the G1
remote's sticks: left stick lx, ly, right stick rx, ry; A, B, back = select, start. Sticks in [-1, 1],
ly and ry positive forward (the device's y axes point down)."""

from __future__ import annotations

import glob
import os
import struct

from cmr_deploy.core.errors import CmrError

EVENT = struct.Struct("<IhBB")  # time (ms), value, type, number
BUTTON, AXIS, INIT = 0x01, 0x02, 0x80
LAYOUT = {"lx": (0, 1.0), "ly": (1, -1.0), "rx": (3, 1.0), "ry": (4, -1.0)}  # stick -> (axis number, sign)
BUTTONS = {"A": 0, "B": 1, "select": 6, "start": 7}  # the remote's button -> the pad's button number
DEADZONE = 0.05


class Gamepad:
    """One joystick device, polled: its sticks (-1..1, the G1 remote's names) and buttons held."""

    def __init__(self, path: str):
        try:
            self.fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as e:
            raise CmrError(f"--gamepad {path}: cannot open it ({e.strerror})") from None
        self.path, self.axes, self.buttons, self._rest = path, {}, {}, b""

    def poll(self) -> bool:
        """Read every event that came since the last poll; True when any did."""
        try:
            data = os.read(self.fd, EVENT.size * 256)
        except BlockingIOError:
            return False
        data = self._rest + data
        n = len(data) // EVENT.size
        self._rest = data[n * EVENT.size :]
        for _, value, kind, number in EVENT.iter_unpack(data[: n * EVENT.size]):
            if kind & ~INIT == AXIS:
                self.axes[number] = value / 32767.0
            elif kind & ~INIT == BUTTON:
                self.buttons[number] = bool(value)
        return n > 0

    def sticks(self) -> dict[str, float]:
        """lx, ly, rx, ry in [-1, 1] (ly, ry forward positive), each zero inside the deadzone."""
        out = {}
        for name, (axis, sign) in LAYOUT.items():
            v = max(-1.0, min(1.0, sign * self.axes.get(axis, 0.0)))
            out[name] = 0.0 if abs(v) < DEADZONE else v
        return out

    def held(self) -> set[str]:
        """The remote's buttons held now."""
        return {b for b, k in BUTTONS.items() if self.buttons.get(k)}

    def close(self) -> None:
        os.close(self.fd)


def find(path: str | None, echo) -> Gamepad | None:
    """The gamepad at `path` (a one-line error when it cannot be opened), else the first /dev/input/js*,
    else None with a one-line notice: it is optional."""
    if path is not None:
        return Gamepad(path)
    for p in sorted(glob.glob("/dev/input/js*")):
        try:
            return Gamepad(p)
        except CmrError:
            continue
    echo("no gamepad found (/dev/input/js*): the keys only")
    return None
