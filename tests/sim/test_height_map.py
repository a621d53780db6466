"""The egocentric height map: a step of known height and position under the grid, yaw rotation."""

from __future__ import annotations

import math

import numpy as np

from cmr_deploy.sim.sensors import BaseState, HeightScanner
from cmr_deploy.sim.terrain import Terrain


def base_at(x, y, z, yaw):
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    return BaseState(
        pos=np.array([[x, y, z]]), rot=rot[None], lin_vel_world=np.zeros((1, 3)), ang_vel_body=np.zeros((1, 3))
    )


def step_terrain(x0: float, height: float) -> Terrain:
    """Flat ground, and a box step of `height` for world x >= x0."""
    return Terrain(boxes=[(np.array([x0 + 5.0, 0.0, height / 2]), np.array([5.0, 5.0, height / 2]))])


def test_grid_layout():
    sc = HeightScanner(15, 15, 0.1)
    assert sc.local.shape == (2, 225)
    np.testing.assert_allclose(sc.local[:, 0], [-0.7, -0.7])
    np.testing.assert_allclose(sc.local[:, 7 * 15 + 7], [0.0, 0.0])


def test_step_ahead_of_the_robot():
    """A 0.12 m step 0.35 m ahead: rows 11..14 (x offset >= 0.4) see it, rows 0..10 do not."""
    sc = HeightScanner(15, 15, 0.1)
    h = sc.scan(step_terrain(1.35, 0.12), base_at(1.0, 0.0, 0.8, 0.0))[0]
    assert h.shape == (15, 15)
    np.testing.assert_allclose(h[11:], 0.12)
    np.testing.assert_allclose(h[:11], 0.0)


def test_yaw_rotates_the_grid():
    """Facing +y (yaw 90 deg) the step along world +x lies to the robot's right (columns, -y side)."""
    sc = HeightScanner(15, 15, 0.1)
    h = sc.scan(step_terrain(0.35, 0.12), base_at(0.0, 0.0, 0.8, math.pi / 2))[0]
    # heading-frame +y (column index up) is world -x; heading-frame -y (low columns) is world +x
    np.testing.assert_allclose(h[:, :3], 0.12)
    np.testing.assert_allclose(h[:, 4:], 0.0)


def test_step_in_env_values(teacher_contract):
    """In the env, the height_map term is pelvis height - terrain height - offset, clipped."""
    import json

    from cmr_deploy.core import contract as C
    from cmr_deploy.sim.env import G1Env

    raw = json.loads(teacher_contract.to_json())
    raw["terms"] = [{"name": "height_map"}]
    raw["height_map"] = {"rows": 15, "cols": 15, "spacing": 0.1, "offset": 0.5, "clip": [-1.0, 1.0]}
    c = C.from_dict(raw)
    env = G1Env(c, step_terrain(0.35, 0.12))
    obs = env.observe(np.zeros((1, 3))).reshape(15, 15)
    z = env.base.pos[0, 2]
    np.testing.assert_allclose(obs[11:], z - 0.12 - 0.5, atol=1e-6)
    np.testing.assert_allclose(obs[:11], z - 0.5, atol=1e-6)
