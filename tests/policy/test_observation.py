"""Observation assembly: order, scales, clips, history layouts, the gait clock."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cmr_deploy.core import contract as C
from cmr_deploy.core.contract import GaitPhase
from cmr_deploy.policy.observation import GaitClock, ObservationBuilder


def small_contract(terms, history=None):
    raw = {
        "joint_names": ["a", "b"],
        "default_pos": [0.0, 0.0],
        "kp": [1.0, 1.0],
        "kd": [0.1, 0.1],
        "terms": terms,
    }
    if history:
        raw["history"] = history
    return C.from_dict(raw)


def values(k: float):
    """One instance's term values, (1, d) each."""
    return {
        "command": np.array([[1.0, 2.0, 3.0]]) * k,
        "dof_pos": np.array([[4.0, 5.0]]) * k,
        "base_ang_vel": np.ones((1, 3)) * k,
    }


def test_order_scale_clip():
    c = small_contract([{"name": "dof_pos", "scale": [1.0, 10.0], "clip": 30}, {"name": "command", "scale": 0.5}])
    obs = ObservationBuilder(c).build(values(1.0))[0]
    np.testing.assert_allclose(obs, [4.0, 30.0, 0.5, 1.0, 1.5])
    assert obs.dtype == np.float32


@pytest.mark.parametrize("layout", ["frame_major", "term_major"])
@pytest.mark.parametrize("newest_first", [True, False])
def test_history_layouts(layout, newest_first):
    hist = {
        "length": 3,
        "terms": [{"name": "dof_pos"}, {"name": "command", "scale": 2.0}],
        "layout": layout,
        "newest_first": newest_first,
    }
    c = small_contract([{"name": "history"}], hist)
    b = ObservationBuilder(c)
    for k in (1.0, 2.0, 3.0):
        obs = b.build(values(k))[0]
    frames = {k: np.concatenate([values(k)["dof_pos"][0], 2.0 * values(k)["command"][0]]) for k in (1.0, 2.0, 3.0)}
    order = [3.0, 2.0, 1.0] if newest_first else [1.0, 2.0, 3.0]
    stack = np.stack([frames[k] for k in order])
    want = (
        stack.reshape(-1)
        if layout == "frame_major"
        else np.concatenate([stack[:, :2].reshape(-1), stack[:, 2:].reshape(-1)])
    )
    np.testing.assert_allclose(obs, want)


def test_history_starts_filled_with_current_frame():
    c = small_contract([{"name": "history"}], {"length": 4, "terms": [{"name": "dof_pos"}]})
    obs = ObservationBuilder(c).build(values(1.0))[0]
    np.testing.assert_allclose(obs, np.tile([4.0, 5.0], 4))


def test_gait_clock_advances_wraps_and_holds():
    clock = GaitClock(GaitPhase(period=1.0, offsets=[0.0, math.pi]), dt=0.02)
    walk, stand = np.array([[0.5, 0.0, 0.0]]), np.zeros((1, 3))
    np.testing.assert_allclose(clock.observe(walk)[0], [0.0, -math.pi])  # pi is reported wrapped, as -pi
    clock.advance()
    ph = clock.observe(walk)[0]
    assert ph[0] == pytest.approx(2 * math.pi * 0.02)
    assert ph[1] == pytest.approx(-math.pi + 2 * math.pi * 0.02)
    np.testing.assert_allclose(clock.observe(stand)[0], [math.pi, math.pi])
    clock.advance()
    np.testing.assert_allclose(clock.observe(walk)[0], [0.0, -math.pi])  # restarts after standing


def test_gait_clock_sin_cos_match_the_phase():
    a = GaitClock(GaitPhase(period=0.8, offsets=[0.0, math.pi]), dt=0.02)
    b = GaitClock(GaitPhase(period=0.8, offsets=[0.0, math.pi]), dt=0.02)
    rng = np.random.default_rng(0)
    for _ in range(300):
        cmd = rng.uniform(-1, 1, (1, 3)) * (rng.random() > 0.1)  # standing now and then
        ph = a.observe(cmd)
        assert np.all((ph >= -math.pi) & (ph < math.pi)) or a.standing[0]
        s, c = b.sin_cos(cmd)
        np.testing.assert_allclose(s, np.sin(ph), atol=1e-12)
        np.testing.assert_allclose(c, np.cos(ph), atol=1e-12)
        a.advance()
        b.advance()


def test_contract_json_is_plain(teacher_contract):
    assert json.loads(teacher_contract.to_json())["phase"]["period"] == 1.0


def test_gait_clock_table_grows_and_follows_each_instance():
    """Over 700 walking steps (past the table's first sizes) with instances restarting at different
    times, the looked-up sin and cos equal those of offsets + k dphi for each instance's own k."""
    cfg = GaitPhase(period=0.8, offsets=[0.0, math.pi])
    clock = GaitClock(cfg, dt=0.02, n=3)
    walk = np.tile([[0.5, 0.0, 0.0]], (3, 1))
    k = np.zeros(3)
    for step in range(700):
        cmd = walk.copy()
        if step % 250 == 100:  # instance 1 stands for a step now and then: it restarts from k = 0
            cmd[1] = 0.0
        s, c = clock.sin_cos(cmd)
        if not cmd[1].any():
            k[1] = -1  # standing this step; the next walking step is k = 0
        ph = np.asarray(cfg.offsets) + np.maximum(k, 0)[:, None] * (2 * math.pi * 0.02 / 0.8)
        walking = k >= 0
        np.testing.assert_allclose(s[walking], np.sin(ph)[walking], atol=1e-12)
        np.testing.assert_allclose(c[walking], np.cos(ph)[walking], atol=1e-12)
        clock.advance()
        k += 1
    assert clock.k.tolist() == [700, 99, 700]  # instance 1 last stood at step 600


def test_tilt_from_the_projected_gravity():
    """The one tilt (issue #61: the viewer, cmr-identify and the runtime's safety each computed it): rad between
    the pelvis z axis and up, a float for one vector, an array for several; rounding past a unit z is clipped."""
    from cmr_deploy.policy.observation import tilt

    assert tilt(np.array([0.0, 0.0, -1.0])) == 0.0 and tilt([0.0, 0.0, -1.0 - 1e-12]) == 0.0
    assert tilt([0.0, 0.0, 1.0]) == pytest.approx(math.pi) and isinstance(tilt([1.0, 0.0, 0.0]), float)
    g = np.array([[0.0, -math.sin(0.3), -math.cos(0.3)], [math.sin(0.1), 0.0, -math.cos(0.1)]])
    np.testing.assert_allclose(tilt(g), [0.3, 0.1])
