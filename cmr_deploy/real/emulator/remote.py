"""The emulated G1's wireless remote: the 40 bytes of the LowState's `wireless_remote`, from a script of
stick and button values (`--remote`) or from the keyboard of the window (`KeyRemote`, with a gamepad beside
it). The sticks jitter by one 11-bit step (REMOTE_LSB), as a live remote's do; a frozen remote's frames do
not change (the fault remote_freeze).

The keyboard's keys (GLFW codes, MuJoCo's viewer passes them): the buttons, held REMOTE_HOLD_S in the
LowState: S start, A, B, Q select (cmr-deploy's own terminal keys); the sticks, held until changed: Up /
Down ly +- STICK_STEP (vx), Left / Right rx -+ STICK_STEP (Left turns left: cmr-deploy's yaw = -rx),
comma / period lx -+ STICK_STEP (comma: vy to the left), Space centres them."""

from __future__ import annotations

import threading
import time

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime.script import load_timed

REMOTE_LSB = 1.0 / 2048  # the scripted sticks' jitter, +-1 of an 11-bit reading: a hand on an analog stick
REMOTE_HOLD_S = 0.3  # s a pressed button stays set in the LowState's remote frame
STICK_STEP = 0.1  # of full stick per key press
BUTTON_KEYS = {83: "start", 65: "A", 66: "B", 81: "select"}  # S, A, B, Q
STICK_KEYS = {265: ("ly", STICK_STEP), 264: ("ly", -STICK_STEP), 263: ("rx", -STICK_STEP),
              262: ("rx", STICK_STEP), 44: ("lx", -STICK_STEP), 46: ("lx", STICK_STEP)}
SPACE = 32


def load_remote(path: str | None) -> list[dict]:
    """A remote script: entries {"t": s, "buttons": [names], "lx", "ly", "rx", "ry", "l2": -1..1}."""
    if path is None:
        return []
    script = load_timed(path, "--remote", {"buttons", "lx", "ly", "rx", "ry", "l2"})
    for e in script:
        bad = [b for b in e.get("buttons", []) if b not in wire.BUTTONS]
        if bad:
            raise CmrError(f"--remote {path}: unknown button '{bad[0]}' (known: {', '.join(wire.BUTTONS)})")
    return script


def remote_at(script: list[dict], t: float, rng: np.random.Generator | None = None) -> np.ndarray:
    """The remote's 40 bytes at t s: the script's buttons and sticks, each stick with +-1 REMOTE_LSB of
    jitter (a live remote's frames change; a frozen one's do not: the fault remote_freeze)."""
    cur = next((e for e in reversed(script) if e["t"] <= t), None)
    if cur is None:
        return np.zeros(40, np.uint8)
    bits = sum(1 << wire.BUTTONS[b] for b in cur.get("buttons", []))
    j = rng.integers(-1, 2, 5) * REMOTE_LSB if rng is not None else np.zeros(5)
    return wire.remote_bytes(bits, cur.get("lx", 0.0) + j[0], cur.get("rx", 0.0) + j[1], cur.get("ry", 0.0) + j[2],
                             cur.get("l2", 0.0) + j[3], cur.get("ly", 0.0) + j[4])


class KeyRemote:
    """The wireless remote as the keyboard plays it: buttons pressed (until REMOTE_HOLD_S after the press)
    and sticks; `frame()` the 40 bytes the LowState carries now. With a gamepad (`evaluate.gamepad`) its
    sticks are the remote's sticks and its buttons are pressed beside the keys'."""

    def __init__(self, pad=None):
        self.pad = pad
        self.sticks = {"lx": 0.0, "ly": 0.0, "rx": 0.0, "ry": 0.0}
        self.pressed: dict[str, float] = {}  # button -> wall time pressed
        self.lock = threading.Lock()

    def key(self, code: int) -> bool:
        """Take a key (the window's thread); True when it is the remote's."""
        with self.lock:
            if code in BUTTON_KEYS:
                self.pressed[BUTTON_KEYS[code]] = time.monotonic()
            elif code in STICK_KEYS:
                axis, step = STICK_KEYS[code]
                self.sticks[axis] = float(np.clip(round(self.sticks[axis] + step, 6), -1.0, 1.0))
            elif code == SPACE:
                self.sticks = dict.fromkeys(self.sticks, 0.0)
            else:
                return False
        return True

    def frame(self, rng: np.random.Generator) -> np.ndarray:
        now = time.monotonic()
        with self.lock:
            held = {b for b, t in self.pressed.items() if now - t < REMOTE_HOLD_S}
            if self.pad is not None:
                self.pad.poll()
                self.sticks = self.pad.sticks()
                held |= self.pad.held()
            s = dict(self.sticks)
        j = rng.integers(-1, 2, 4) * REMOTE_LSB
        return wire.remote_bytes(sum(1 << wire.BUTTONS[b] for b in held), lx=s["lx"] + j[0], rx=s["rx"] + j[1],
                                 ry=s["ry"] + j[2], ly=s["ly"] + j[3])
