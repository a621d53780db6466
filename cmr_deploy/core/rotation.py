"""Rotations as numpy, batched over a leading axis: a body -> world matrix's heading, and unit quaternions
(w, x, y, z) as matrices. Below every wing that turns a quaternion or a heading into numbers: the
simulator's sensors, a motion clip's reference (`policy.motion`)."""

from __future__ import annotations

import numpy as np


def yaw_of(rot: np.ndarray) -> np.ndarray:
    """(n,) heading angles (rad) of (n, 3, 3) body -> world rotations: atan2 of their x axes in the world plane."""
    return np.arctan2(rot[:, 1, 0], rot[:, 0, 0])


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
