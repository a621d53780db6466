"""Proprioception read from MuJoCo state, in the frames the contract states, batched over instances.

MuJoCo conventions used here: quaternions are (w, x, y, z); the free joint's qvel[0:3] is the
world-frame linear velocity of the base, qvel[3:6] its angular velocity in the base (body) frame.
Every array carries a leading instance axis n (one row per simulated G1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_deploy.core.rotation import quats_to_mats, yaw_of  # noqa: F401 - re-exported for the sensors' callers


def roll_pitch_of(rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n,) roll and pitch (rad, ZYX Euler) of (n, 3, 3) body -> world rotations."""
    s = np.minimum(-rot[:, 2, 0], 1.0)  # sin(pitch), clipped into [-1, 1] against rounding
    return np.arctan2(rot[:, 2, 1], rot[:, 2, 2]), np.arcsin(np.maximum(s, -1.0, out=s))


def to_body(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(n, 3) world vectors v in the body frame: R^T v, written out per component (no BLAS, so each
    instance's result does not depend on how many are batched)."""
    return rot[:, 0, :] * v[:, 0:1] + rot[:, 1, :] * v[:, 1:2] + rot[:, 2, :] * v[:, 2:3]


@dataclass
class BaseState:
    """Base (pelvis) kinematics of n instances at one instant."""

    pos: np.ndarray  # (n, 3) world frame, m
    rot: np.ndarray  # (n, 3, 3) body -> world rotation
    lin_vel_world: np.ndarray  # (n, 3) m/s, world frame
    ang_vel_body: np.ndarray  # (n, 3) rad/s, body frame

    @property
    def lin_vel_body(self) -> np.ndarray:
        return to_body(self.rot, self.lin_vel_world)

    @property
    def projected_gravity(self) -> np.ndarray:
        """(n, 3) unit gravity direction (0, 0, -1) in the body frame: minus the third row of rot."""
        return -self.rot[:, 2]

    @property
    def yaw(self) -> np.ndarray:
        return yaw_of(self.rot)

    def heading_velocity(self) -> np.ndarray:
        """(n, 3) (vx, vy, yaw rate) in the yaw (heading) frame; see `heading_velocity`."""
        return heading_velocity(self.rot, self.lin_vel_world, self.ang_vel_body)


def heading_velocity(rot: np.ndarray, lin_vel_world: np.ndarray, ang_vel_body: np.ndarray) -> np.ndarray:
    """(N, 3) planar velocity (vx, vy) rotated by -yaw into the heading frame, and yaw rate = (R w_body)_z.

    rot (N, 3, 3) body -> world; lin_vel_world (N, 3) m/s; ang_vel_body (N, 3) rad/s.
    """
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    vx, vy = lin_vel_world[:, 0], lin_vel_world[:, 1]
    r2, w = rot[:, 2, :], ang_vel_body
    wz = r2[:, 0] * w[:, 0] + r2[:, 1] * w[:, 1] + r2[:, 2] * w[:, 2]
    return np.stack((c * vx + s * vy, -s * vx + c * vy, wz), axis=1)


class HeightScanner:
    """Egocentric grid of terrain heights: rows x cols points, `spacing` apart, centred on the pelvis
    and rotated by its yaw only. Row r lies along +x of the heading frame (back to front), column c
    along +y (right to left). Only the terrain counts (an exact query, never the robot's geoms).
    """

    def __init__(self, rows: int, cols: int, spacing: float):
        xs = (np.arange(rows) - (rows - 1) / 2) * spacing
        ys = (np.arange(cols) - (cols - 1) / 2) * spacing
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        self.shape = (rows, cols)
        self.local = np.stack((gx.ravel(), gy.ravel()))  # (2, P) heading-frame offsets, m
        self.last_points = np.zeros((1, *self.local.shape))  # (n, 2, P) world (x, y) of the last scan

    def points(self, base: BaseState) -> np.ndarray:
        """(n, 2, P) world (x, y) of the grid points: x = c lx - s ly + px, y = s lx + c ly + py."""
        yaw = base.yaw[:, None]
        c, s = np.cos(yaw), np.sin(yaw)
        lx, ly = self.local
        out = np.empty((len(yaw), 2, lx.size))
        x, y = out[:, 0], out[:, 1]
        np.multiply(c, lx, out=x)
        x -= s * ly
        x += base.pos[:, 0:1]
        np.multiply(s, lx, out=y)
        y += c * ly
        y += base.pos[:, 1:2]
        return out

    def scan(self, terrain, base: BaseState) -> np.ndarray:
        """(n, rows, cols) terrain heights (m, world z) under the grid points."""
        self.last_points = p = self.points(base)
        return terrain.height_at(p[:, 0], p[:, 1]).reshape(-1, *self.shape)


FOOT_GEOMS = ("left_foot", "right_foot")  # the project's G1 model (robots/g1_mjcf)


class FootSensor:
    """Contact state of the feet of n instances: contact (n, F) bool, world-frame contact force split
    into horizontal (n, F) and vertical (n, F) magnitudes (N), foot height (n, F) above the terrain
    (m, the geom's centre z minus the terrain under it). For training rewards; needs the named geoms."""

    def __init__(self, model, names: tuple[str, ...] = FOOT_GEOMS):
        import mujoco

        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]
        missing = [n for n, i in zip(names, ids) if i < 0]
        if missing:
            from cmr_deploy.core.errors import CmrError

            raise CmrError(f"robot model: no foot geom '{missing[0]}' (needed for training rewards)")
        self.model, self.ids = model, np.asarray(ids)
        self._slot = {g: k for k, g in enumerate(ids)}
        self._f6 = np.zeros(6)

    def read(self, datas: list, terrain) -> dict[str, np.ndarray]:
        import mujoco

        n, nf = len(datas), len(self.ids)
        fz, fxy = np.zeros((n, nf)), np.zeros((n, nf))
        pos = np.zeros((n, nf, 3))
        m, f6 = self.model, self._f6
        for i, d in enumerate(datas):
            pos[i] = d.geom_xpos[self.ids]
            for c in range(d.ncon):
                con = d.contact[c]
                k = self._slot.get(con.geom1, self._slot.get(con.geom2))
                if k is None:
                    continue
                mujoco.mj_contactForce(m, d, c, f6)
                world = con.frame.reshape(3, 3).T @ f6[:3]  # contact frame (normal first) -> world
                fz[i, k] += abs(world[2])
                fxy[i, k] += float(np.hypot(world[0], world[1]))
        height = pos[:, :, 2] - terrain.height_at(pos[:, :, 0], pos[:, :, 1])
        return {"contact": fz > 1.0, "force_z": fz, "force_xy": fxy, "height": height}
