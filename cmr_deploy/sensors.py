"""Proprioception read from MuJoCo state, in the frames the contract states.

MuJoCo conventions used here: quaternions are (w, x, y, z); the free joint's qvel[0:3] is the
world-frame linear velocity of the base, qvel[3:6] its angular velocity in the base (body) frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np


def yaw_of(rot: np.ndarray) -> float:
    """Heading angle (rad) of a body -> world rotation matrix: atan2 of its x axis in the world plane."""
    return math.atan2(rot[1, 0], rot[0, 0])


def roll_pitch_of(rot: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad, ZYX Euler) of a body -> world rotation matrix."""
    r20, r21, r22 = rot[2].tolist()
    return math.atan2(r21, r22), math.asin(min(1.0, max(-1.0, -r20)))


@dataclass
class BaseState:
    """Base (pelvis) kinematics at one instant."""

    pos: np.ndarray  # world frame, m
    rot: np.ndarray  # body -> world rotation
    lin_vel_world: np.ndarray  # m/s, world frame
    ang_vel_body: np.ndarray  # rad/s, body frame

    @property
    def lin_vel_body(self) -> np.ndarray:
        return self.rot.T @ self.lin_vel_world

    @property
    def projected_gravity(self) -> np.ndarray:
        """Unit gravity direction (0, 0, -1) in the body frame: minus the third row of rot."""
        return -self.rot[2]

    @property
    def yaw(self) -> float:
        return yaw_of(self.rot)

    def heading_velocity(self) -> np.ndarray:
        """(vx, vy, yaw rate) in the yaw (heading) frame; see `heading_velocity`."""
        return heading_velocity(self.rot[None], self.lin_vel_world[None], self.ang_vel_body[None])[0]


def heading_velocity(rot: np.ndarray, lin_vel_world: np.ndarray, ang_vel_body: np.ndarray) -> np.ndarray:
    """(N, 3) planar velocity (vx, vy) rotated by -yaw into the heading frame, and yaw rate = (R w_body)_z.

    rot (N, 3, 3) body -> world; lin_vel_world (N, 3) m/s; ang_vel_body (N, 3) rad/s.
    """
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    vx, vy = lin_vel_world[:, 0], lin_vel_world[:, 1]
    wz = np.einsum("nj,nj->n", rot[:, 2, :], ang_vel_body)
    return np.stack((c * vx + s * vy, -s * vx + c * vy, wz), axis=1)


def quats_to_mats(quat: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices (body -> world) of (N, 4) unit quaternions (w, x, y, z)."""
    w, x, y, z = quat.T
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), axis=-1),
            np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), axis=-1),
            np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), axis=-1),
        ),
        axis=1,
    )


def read_base(qpos: np.ndarray, qvel: np.ndarray, qadr: int, vadr: int, out: BaseState | None = None) -> BaseState:
    """Base state from the free joint at qpos[qadr:qadr+7], qvel[vadr:vadr+6]; written into `out`'s
    arrays when given (the env's per-step path: no allocations), else a new BaseState."""
    if out is None:
        out = BaseState(pos=np.zeros(3), rot=np.zeros((3, 3)), lin_vel_world=np.zeros(3), ang_vel_body=np.zeros(3))
    out.pos[:] = qpos[qadr : qadr + 3]
    mujoco.mju_quat2Mat(out.rot.reshape(9), qpos[qadr + 3 : qadr + 7])
    out.lin_vel_world[:] = qvel[vadr : vadr + 3]
    out.ang_vel_body[:] = qvel[vadr + 3 : vadr + 6]
    return out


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
        self.local = np.stack((gx.ravel(), gy.ravel()))  # (2, N) heading-frame offsets, m
        self.last_points = np.zeros_like(self.local)  # world (x, y) of the last scan

    def points(self, base: BaseState) -> np.ndarray:
        """(2, N) world (x, y) of the grid points."""
        yaw = base.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array(((c, -s), (s, c)))
        return rot @ self.local + base.pos[:2, None]

    def scan(self, terrain, base: BaseState) -> np.ndarray:
        """(rows, cols) terrain heights (m, world z) under the grid points."""
        self.last_points = self.points(base)
        return terrain.height_at(*self.last_points).reshape(self.shape)
