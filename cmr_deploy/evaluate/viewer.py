"""`cmr-sim2sim --viewer`: episodes of one policy in MuJoCo's window, in real time (x `speed`), driven by
a person (`evaluate.drive`: the keys' commands and pushes); the one environment and episode loop of every
other run, so the metrics, the results file and the Rerun recording are those of any run, with the
commands given. On screen: the policy and its contract, the command, the base's velocity in the heading
frame, its tilt, the time, and the keys. The window is drawn at most FPS times a second.

Needs a display (X or Wayland); without one, a one-line error naming the headless ways."""

from __future__ import annotations

import os
import time

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate.drive import HELP, Driver
from cmr_deploy.policy.observation import tilt

FPS = 30.0  # window draws per second of wall time


def need_display() -> None:
    """A one-line error when no display is there to open a window on."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise CmrError("--viewer needs a display (DISPLAY is not set); without one, record with --rrd and open it "
                       "in Rerun's web viewer (--web), or run under Xvfb (xvfb-run)")


def _texts(policy, env, driver: Driver, t: float, state: str) -> list:
    import mujoco

    c = policy.contract
    v = env.base.heading_velocity()[0]
    lean = tilt(env.base.projected_gravity[0])
    left = "\n".join(["policy", "command", "velocity", "tilt", "time", "", "keys", ""])
    right = "\n".join([f"{policy.path.name}: {len(c.action_joints)} actions, {c.control_dt * 1000:.0f} ms",
                       "vx {:+.2f}  vy {:+.2f}  yaw {:+.2f}".format(*driver.cmd),
                       "vx {:+.2f}  vy {:+.2f}  yaw {:+.2f}".format(*v), f"{lean:.2f} rad",
                       f"{t:.2f} s  {state}", "", *HELP.split("; ")])
    return [(mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT, left, right)]


def wait_closed(timeout: float = 5.0) -> None:
    """After a passive window's `with` block: wait for MuJoCo's viewer thread (a daemon) to end, so that it
    does not tear down its GL context while the interpreter exits (under Xvfb that crashed the process
    after its results were written: a segfault, or a corrupted heap, in 2 of 5 runs)."""
    import threading

    import mujoco.viewer

    for t in threading.enumerate():
        if getattr(t, "_target", None) is mujoco.viewer._launch_internal:
            t.join(timeout)


def follow(viewer, env) -> None:
    """The window's camera follows the pelvis, 3 m away, from the front left and a little above; a brighter
    headlight (the model's visual settings only: no physics reads them)."""
    import mujoco

    with viewer.lock():
        env.model.vis.headlight.ambient[:] = 0.35
        env.model.vis.headlight.diffuse[:] = 0.7
        cam = viewer.cam
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = env.robot.base_body
        cam.distance, cam.azimuth, cam.elevation = 3.0, 135.0, -15.0


class Pacer:
    """Real time x speed for the episode's steps, the window drawn at most FPS times a second, pauses held."""

    def __init__(self, viewer, policy, env, driver: Driver, speed: float):
        self.v, self.policy, self.env, self.driver, self.speed = viewer, policy, env, driver, speed
        self.t0, self.steps, self.drawn = time.monotonic(), 0, 0.0
        self.behind = 0  # steps that came later than real time x speed (a slow machine)

    def start(self) -> None:
        self.t0, self.steps = time.monotonic(), 0

    def draw(self, state: str, force: bool = False) -> None:
        now = time.monotonic()
        if force or now - self.drawn >= 1.0 / FPS:
            self.v.set_texts(_texts(self.policy, self.env, self.driver, self.steps * self.env.dt, state))
            self.v.sync()
            self.drawn = now

    def on_step(self, env, obs, action, latent) -> None:
        """After every policy step: wait for real time, draw, hold while paused (N: one step)."""
        self.steps += 1
        due = self.t0 + self.steps * env.dt / self.speed
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        else:
            self.behind += 1
        self.draw("running")
        while self.driver.paused and self.v.is_running() and not self.driver.step_once.is_set():
            self.draw("paused (P: resume, N: one step)", force=True)
            time.sleep(1.0 / FPS)
        if self.driver.step_once.is_set():
            self.driver.step_once.clear()
        self.t0 = time.monotonic() - self.steps * env.dt / self.speed  # a pause does not make it hurry
        if not self.v.is_running():
            self.driver.reset = True  # the window closed: the episode ends here


def drive(policy, cfg, env_cfg, recorder=None, speed: float = 1.0, echo=print, gamepad: str | None = None) -> dict:
    """Up to `cfg.episodes` driven episodes in the window, one after the other (each ends by its duration,
    a fall or Backspace; closing the window ends the run); their results, with what was done (`driven`)."""
    need_display()
    import mujoco.viewer

    from cmr_deploy.core.errors import one_line
    from cmr_deploy.evaluate.drive import ended_by
    from cmr_deploy.evaluate.episodes import make_env, result_of, run_episode
    from cmr_deploy.evaluate.gamepad import find

    pad = find(gamepad, echo)
    env = make_env(policy.contract, cfg, env_cfg, 1)
    driver = Driver(cfg.commands, env.dt, pad)
    try:
        v = mujoco.viewer.launch_passive(env.model, env.data, key_callback=driver.key, show_left_ui=False,
                                         show_right_ui=False)
    except Exception as e:  # GLFW: no display it can open
        raise CmrError(f"--viewer: MuJoCo's window did not open ({one_line(e, 120)})") from None
    echo(f"keys: {HELP}")
    results, driven = [], []
    with v:
        follow(v, env)
        pacer = Pacer(v, policy, env, driver, speed)
        for k in range(cfg.episodes):
            if not v.is_running():
                break
            driver.begin()
            pacer.start()
            res = run_episode(env, policy, cfg, k, on_step=pacer.on_step, recorder=recorder, live=driver)
            results.append(res)
            driven.append({"index": k, "steps": driver.k, "ended_by": ended_by(driver, res), "events": driver.events})
            v_end = env.base.heading_velocity()[0]
            echo(f"episode {k}: {driven[-1]['ended_by']} after {driver.k * env.dt:.1f} s, {len(driver.events)} events; "
                 "velocity at the end vx {:+.2f} vy {:+.2f} yaw {:+.2f}".format(*v_end))
    wait_closed()
    if pad is not None:
        pad.close()
    if pacer.behind:
        echo(f"{pacer.behind} steps came later than real time x {speed:g} (the machine is slower than the run)")
    return {**result_of(policy, cfg, env, env_cfg, results), "driven": driven}
