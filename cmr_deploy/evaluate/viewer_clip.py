"""`cmr-sim2sim --viewer` on a motion policy: its clip's episodes in MuJoCo's window in real time (x speed),
the reference it tracks drawn as a translucent second robot beside it (evaluate.record_clip's pose), the
frame, the time and the joint error on screen. Closing the window ends the run; the metrics and results
are those of the same episodes without a window."""

from __future__ import annotations

import time

import mujoco
import numpy as np

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.evaluate.record_clip import ClipTrace
from cmr_deploy.evaluate.viewer import FPS, follow, need_display, wait_closed

GHOST_ALPHA = 0.3  # the reference robot's opacity in the window


class WatchTrace(ClipTrace):
    """A ClipTrace that, after each step, draws the reference into the window's scene and keeps real time."""

    def __init__(self, env, anchor: int, viewer, speed: float, label: str):
        super().__init__(env, anchor)
        self.v, self.speed, self.label = viewer, speed, label
        self.opt, self.pert = mujoco.MjvOption(), mujoco.MjvPerturb()
        self.t0, self.n, self.drawn = time.monotonic(), 0, 0.0

    def step(self, ref: dict, head: np.ndarray, p_rob0: np.ndarray, p_ref0: np.ndarray) -> None:
        super().step(ref, head, p_rob0, p_ref0)
        self.n += 1
        if not self.v.is_running():  # the window closed: the episode runs out unwatched, at full speed
            return
        wait = self.t0 + self.n * self.env.dt / self.speed - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        now = time.monotonic()
        if now - self.drawn < 1.0 / FPS:
            return
        self.drawn = now
        with self.v.lock():
            scn = self.v.user_scn
            scn.ngeom = 0
            mujoco.mjv_addGeoms(self.env.model, self.ghost, self.opt, self.pert, mujoco.mjtCatBit.mjCAT_DYNAMIC, scn)
            for g in scn.geoms[: scn.ngeom]:
                g.rgba[3] = GHOST_ALPHA
        texts = "\n".join([self.label, f"{self.n * self.env.dt:.2f} s",
                           f"joint error {self.joint_error[-1]:.3f} rad"])
        self.v.set_texts([(mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_TOPLEFT,
                           "clip\ntime\ntracking", texts)])
        self.v.sync()


def watch(policy, run, shared, speed: float = 1.0, echo=print) -> list[dict]:
    """The run's episodes in the window, one after the other (closing it ends the run); their metrics."""
    import mujoco.viewer

    from cmr_deploy.evaluate import motion

    need_display()
    env, _, ids, _ = shared
    try:
        v = mujoco.viewer.launch_passive(env.model, env.data, show_left_ui=False, show_right_ui=False)
    except Exception as e:  # GLFW: no display it can open
        raise CmrError(f"--viewer: MuJoCo's window did not open ({one_line(e, 120)})") from None
    rows = []
    with v:
        follow(v, env)
        for i in range(run.episodes):
            if not v.is_running():
                break
            trace = WatchTrace(env, ids[0], v, speed, f"{policy.path.name}: episode {i} (seed {run.seed + i})")
            rows.append(motion.episode(shared, run, i, trace=trace))
            echo(f"episode {i}: {'completed' if rows[-1]['completed'] else rows[-1]['ended']} after "
                 f"{trace.n * env.dt:.1f} s")
    wait_closed()
    return rows
