"""The gantry that holds the emulated G1's pelvis, as unitree_mujoco's ElasticBand: its state, its keys and
its force, in one place.

It holds the pelvis (a spring-damper on its position and orientation, about where the robot started) until
`band_s` seconds after the first command that holds a pose (kp > 0: cmr-deploy's ramp), as a real G1 hangs
on its gantry through damping, the ramp and the hold and is lowered as the policy takes over. The window's
keys (`window`) take it over: 7 lowers it by GANTRY_STEP_M, 8 raises it (each holds the robot), 9 lets the
robot go or takes it again. A robot on a rigid stand (the emulator's hang_m) is held by a weld, not here."""

from __future__ import annotations

import mujoco
import numpy as np

GANTRY_STEP_M = 0.05
LOWER, RAISE, RELEASE = 55, 56, 57  # GLFW codes of 7, 8, 9 (MuJoCo's viewer passes them)
BAND_K, BAND_D, BAND_KR, BAND_DR = 3000.0, 300.0, 300.0, 30.0  # N/m, N s/m, N m/rad, N m s/rad


class Gantry:
    """The gantry's state (its keys' say, how far they moved it, when its band_s started) and its force."""

    def __init__(self, band_s: float, home: np.ndarray, rigid: bool = False):
        self.band_s = band_s
        self.home = home  # the pelvis's free-joint qpos at the start (x, y, z, quaternion w, x, y, z)
        self.rigid = rigid  # welded to the world (the one environment's hang_m): held for good, no force here
        self.mode: str | None = None  # the gantry's keys: "hold", "free" (else band_s's rule)
        self.lift = 0.0  # m the gantry's keys raised (+) or lowered (-) the pelvis's hold
        self.enabled_at: float | None = None  # when a command first enabled the motors

    def enabled(self, t: float) -> None:
        """A command holds a pose at t s (kp > 0); the first starts band_s."""
        if self.enabled_at is None:
            self.enabled_at = t

    def key(self, code: int, t: float) -> bool:
        """The window's gantry keys at t s: 7 lower, 8 raise, 9 let go or take the robot again; True when
        it is the gantry's."""
        if code in (LOWER, RAISE):
            self.lift += GANTRY_STEP_M if code == RAISE else -GANTRY_STEP_M
            self.mode = "hold"
        elif code == RELEASE:
            self.mode = "hold" if self.mode == "free" or (self.mode is None and not self.holding(t)) else "free"
        else:
            return False
        return True

    def holding(self, t: float) -> bool:
        """Whether the gantry holds at t s: its keys' say, else until band_s after the first stiff command."""
        if self.mode is not None:
            return self.mode == "hold"
        release = self.enabled_at is not None and t >= self.enabled_at + self.band_s
        return self.band_s > 0 and not release

    def force(self, t: float, d: mujoco.MjData, body: int, qadr: int, vadr: int) -> bool:
        """The gantry's force on the pelvis (body `body`, its free joint at qpos `qadr`, qvel `vadr`) into
        d.xfrc_applied; True while it holds."""
        if self.rigid:
            return True
        xfrc = d.xfrc_applied[body]
        if not self.holding(t):
            xfrc[:] = 0.0
            return False
        q, v = qadr, vadr
        home = self.home[:3] + (0.0, 0.0, self.lift)
        xfrc[:3] = BAND_K * (home - d.qpos[q : q + 3]) - BAND_D * d.qvel[v : v + 3]
        err = np.zeros(3)
        mujoco.mju_subQuat(err, self.home[3:7], d.qpos[q + 3 : q + 7])  # body-frame rotation to home
        rot = d.xmat[body].reshape(3, 3)
        xfrc[3:] = rot @ (BAND_KR * err - BAND_DR * d.qvel[v + 3 : v + 6])
        return True
