"""Proprioception read from MuJoCo state, in the frames the contract states.

MuJoCo conventions used here: quaternions are (w, x, y, z); the free joint's qvel[0:3] is the
world-frame linear velocity of the base, qvel[3:6] its angular velocity in the base (body) frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

GRAVITY_DIR = np.array([0.0, 0.0, -1.0])


def quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body -> world) of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def yaw_of(rot: np.ndarray) -> float:
    """Heading angle (rad) of a body -> world rotation matrix: atan2 of its x axis in the world plane."""
    return float(np.arctan2(rot[1, 0], rot[0, 0]))


def roll_pitch_of(rot: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad, ZYX Euler) of a body -> world rotation matrix."""
    return float(np.arctan2(rot[2, 1], rot[2, 2])), float(np.arcsin(np.clip(-rot[2, 0], -1.0, 1.0)))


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
        """Unit gravity direction in the body frame."""
        return self.rot.T @ GRAVITY_DIR

    @property
    def yaw(self) -> float:
        return yaw_of(self.rot)

    def heading_velocity(self) -> np.ndarray:
        """(vx, vy, yaw rate): planar velocity in the yaw (heading) frame, yaw rate = world z of omega."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        vx, vy = self.lin_vel_world[0], self.lin_vel_world[1]
        wz = (self.rot @ self.ang_vel_body)[2]
        return np.array([c * vx + s * vy, -s * vx + c * vy, wz])


def read_base(qpos: np.ndarray, qvel: np.ndarray, qadr: int, vadr: int) -> BaseState:
    """Base state from the free joint at qpos[qadr:qadr+7], qvel[vadr:vadr+6]."""
    return BaseState(
        pos=qpos[qadr : qadr + 3].copy(),
        rot=quat_to_mat(qpos[qadr + 3 : qadr + 7]),
        lin_vel_world=qvel[vadr : vadr + 3].copy(),
        ang_vel_body=qvel[vadr + 3 : vadr + 6].copy(),
    )
