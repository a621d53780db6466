"""Terrains: determinism, exact height queries (checked against MuJoCo ray casts), the start pad."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cmr_deploy.core.errors import CmrError
from cmr_deploy.sim.terrain import PAD, TERRAINS, Terrain, make_terrain


def terrain_model(t: Terrain) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = mujoco.MjSpec()
    t.add_to(spec)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def ray_heights(m, d, pts: np.ndarray) -> np.ndarray:
    gid = np.zeros(1, np.int32)
    out = []
    for x, y in pts:
        dist = mujoco.mj_ray(m, d, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]), None, 1, -1, gid)
        out.append(5.0 - dist)
    return np.array(out)


@pytest.mark.parametrize("name", TERRAINS)
def test_height_query_matches_mujoco_geometry(name):
    t = make_terrain(name, difficulty=0.7, seed=3)
    m, d = terrain_model(t)
    pts = np.random.default_rng(1).uniform(-7.5, 7.5, (400, 2))
    err = np.abs(ray_heights(m, d, pts) - t.height_at(pts[:, 0], pts[:, 1]))
    # boxes and planes exact; heightfields: bilinear vs MuJoCo's two triangles per 5 cm cell
    assert err.max() <= (0.003 if name in ("uneven", "slope") else 1e-9), err.max()


@pytest.mark.parametrize("name", TERRAINS)
def test_start_pad_is_flat_at_zero(name):
    t = make_terrain(name, difficulty=1.0, seed=0)
    g = np.linspace(-PAD * 0.95, PAD * 0.95, 9)
    gx, gy = np.meshgrid(g, g)
    np.testing.assert_allclose(t.height_at(gx, gy), 0.0, atol=1e-12)


def test_deterministic_and_seeded():
    a, b, c = (make_terrain("uneven", 0.5, s) for s in (4, 4, 5))
    np.testing.assert_array_equal(a.grid, b.grid)
    assert not np.array_equal(a.grid, c.grid)
    assert (
        make_terrain("stepping_stones", 0.5, 1).boxes[5][0].tolist()
        == make_terrain("stepping_stones", 0.5, 1).boxes[5][0].tolist()
    )


def test_difficulty_scales_the_hard_part():
    easy, hard = make_terrain("uneven", 0.0, 0), make_terrain("uneven", 1.0, 0)
    assert np.ptp(hard.grid) > 2.5 * np.ptp(easy.grid)
    assert make_terrain("stairs_up", 1.0).riser > make_terrain("stairs_up", 0.0).riser
    assert make_terrain("balance_beam", 1.0).width < make_terrain("balance_beam", 0.0).width
    assert make_terrain("III").name == "stairs_up"


def test_bad_terrain_names_and_difficulty():
    with pytest.raises(CmrError, match="unknown terrain 'lava'"):
        make_terrain("lava")
    with pytest.raises(CmrError, match="difficulty must be in"):
        make_terrain("uneven", 1.5)


@pytest.mark.parametrize("name", TERRAINS)
def test_point_query_equals_vectorized_query(name):
    t = make_terrain(name, difficulty=0.6, seed=2)
    pts = np.random.default_rng(5).uniform(-9, 9, (500, 2))
    vec = t.height_at(pts[:, 0], pts[:, 1])
    one = np.array([t.height_at_point(float(x), float(y)) for x, y in pts])
    np.testing.assert_allclose(one, vec, atol=1e-12)
