"""cmr-robot-sim --viewer: the emulated G1 in MuJoCo's window while cmr-deploy drives it over DDS, with the
keyboard as the robot's wireless remote and the gantry on keys, as unitree_mujoco's elastic band.

The window shows a copy of the robot's state, drawn at most FPS times a second on a thread of its own:
the emulator's 500 Hz loop never waits for the drawing. Keys (GLFW codes, MuJoCo's viewer passes them):

- the remote's (`remote.KeyRemote`): buttons, held REMOTE_HOLD_S in the LowState: S start, A, B, Q select
  (cmr-deploy's own terminal keys); its sticks, held until changed: Up / Down ly +- 0.1 (vx), Left / Right
  rx -+ 0.1 (Left turns left: cmr-deploy's yaw = -rx), comma / period lx -+ 0.1 (comma: vy to the left),
  Space centres them; the sticks jitter by one 11-bit step, as a live remote's do;
- the gantry's (`gantry.Gantry`): 7 lowers it by GANTRY_STEP_M, 8 raises it, 9 lets the robot go or takes
  it again."""

from __future__ import annotations

import threading
import time

FPS = 30.0
HELP = ("remote: S start, A, B, Q select; Up/Down ly, Left/Right rx, ,/. lx, Space centre; gantry: 7 lower, "
        "8 raise, 9 let go / take")


class Window:
    """MuJoCo's window on a copy of the emulator's state, on a thread of its own."""

    def __init__(self, emu, echo=print):
        import mujoco

        self.emu, self.echo = emu, echo
        self.m = emu.env.model
        self.d = mujoco.MjData(self.m)
        self.closed = threading.Event()
        self._stop = threading.Event()  # the emulator is ending: close the window
        self._t = threading.Thread(target=self._run, daemon=True)

    def start(self) -> None:
        self.echo(f"keys: {HELP}")
        self._t.start()

    def close(self, timeout: float = 5.0) -> None:
        """Close the window and wait for its threads (this one's and MuJoCo's viewer's) to end, before the
        emulator's process exits: a daemon thread torn down with its GL context at the interpreter's exit
        crashed the process under Xvfb (a segfault in 3 of 6 runs of --viewer --duration 3)."""
        from cmr_deploy.evaluate.viewer import wait_closed

        self._stop.set()
        if self._t.is_alive():
            self._t.join(timeout)
        wait_closed(timeout)

    def key(self, code: int) -> None:
        if not self.emu.remote_keys.key(code):
            self.emu.gantry.key(code, self.emu.t)

    def _run(self) -> None:
        import mujoco
        import mujoco.viewer

        with mujoco.viewer.launch_passive(self.m, self.d, key_callback=self.key, show_left_ui=False,
                                          show_right_ui=False) as v:
            with v.lock():
                self.m.vis.headlight.ambient[:], self.m.vis.headlight.diffuse[:] = 0.35, 0.7  # drawing only
                v.cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
                v.cam.trackbodyid = self.emu.pelvis
                v.cam.distance, v.cam.azimuth, v.cam.elevation = 3.0, 135.0, -15.0
            while v.is_running() and not self._stop.is_set():
                with v.lock():
                    self.d.qpos[:] = self.emu.data.qpos  # a snapshot of the robot (the physics thread's)
                    mujoco.mj_forward(self.m, self.d)
                v.set_texts([(None, None, "gantry\nremote\nkeys\n", self._status())])
                v.sync()
                time.sleep(1.0 / FPS)
        self.closed.set()

    def _status(self) -> str:
        g, r = self.emu.gantry, self.emu.remote_keys
        gantry = {"hold": "held (key 9)", "free": "let go (key 9)"}.get(g.mode, "automatic") + f", {g.lift:+.2f} m"
        sticks = "  ".join(f"{k} {v:+.1f}" for k, v in r.sticks.items()) + (f" (gamepad {r.pad.path})" if r.pad else "")
        return f"{gantry}\n{sticks}\n" + HELP.replace("; gantry", "\ngantry")
