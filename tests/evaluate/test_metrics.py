"""Metric formulas on small cases computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cmr_deploy.evaluate.metrics import EpisodeRecord, episode_metrics, summarize


def pose(x, y, yaw=0.0):
    return [x, y, 0.8, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def record():
    r = EpisodeRecord(3, n_joints=2, n_actions=2)
    r.start(pose(0.0, 0.0))
    r.add([1.0, 0.0, 0.5], pose(1.0, 0.0), [0, 0, 0, 0, 0, 0], [2.0, -1.0], [1.0, 3.0], [0.0, 0.0])
    r.add([1.0, 0.0, 0.5], pose(2.0, 0.0), [1, 0, 0, 0, 0, 0.5], [0.0, 4.0], [2.0, 1.0], [1.0, 0.0])
    r.add([0.0, 1.0, 0.0], pose(3.0, 4.0), [0, 0, 0, 0, 0, 0], [1.0, 1.0], [0.0, 0.0], [1.0, 2.0])
    return r


def test_episode_metrics_by_hand():
    m = episode_metrics(record(), dt=0.5, fell=False)
    # errors: ||(1,0,.5)||, 0, ||(0,1,0)||
    assert m["tracking_error"] == pytest.approx((np.sqrt(1.25) + 0 + 1) / 3)
    assert m["tracking_error_lin"] == pytest.approx((1 + 0 + 1) / 3)
    assert m["tracking_error_yaw"] == pytest.approx(0.5 / 3)
    # power: |2*1|+|-1*3| = 5; |0*2|+|4*1| = 4; 0
    assert m["joint_power"] == pytest.approx(3.0)
    assert m["dof_vel"] == pytest.approx((10 + 5 + 0) / 3)
    # acc: ((1,-2)/.5)^2 -> 4+16=20; ((-2,-1)/.5)^2 -> 16+4=20
    assert m["dof_acc"] == pytest.approx(20.0)
    # rate: (1,0)^2 = 1; (0,2)^2 = 4
    assert m["action_rate"] == pytest.approx(2.5)
    # smoothness: a2 - 2 a1 + a0 = (1-2+0, 2-0+0) = (-1, 2) -> 5
    assert m["action_smoothness"] == pytest.approx(5.0)
    assert m["distance"] == pytest.approx(5.0)
    assert m["episode_length"] == pytest.approx(1.5)
    assert m["fall_rate"] == 0.0


def test_measured_velocity_is_in_heading_frame():
    """A base yawed by 90 deg moving along world +y moves forward (+vx) in its own heading frame."""
    r = EpisodeRecord(1, 1, 1)
    r.start(pose(0, 0, math.pi / 2))
    # body-frame angular velocity about the body z axis = world yaw rate
    r.add([1.0, 0.0, 0.3], pose(0, 0, math.pi / 2), [0, 1.0, 0, 0, 0, 0.3], [0.0], [0.0], [0.0])
    np.testing.assert_allclose(r.measured, [[1.0, 0.0, 0.3]], atol=1e-12)
    assert episode_metrics(r, 0.02, False)["tracking_error"] == pytest.approx(0.0, abs=1e-12)


def test_summary_mean_std():
    eps = [episode_metrics(record(), 0.5, fell) for fell in (False, True)]
    s = summarize(eps)
    assert s["fall_rate"] == {"mean": 0.5, "std": 0.5}
    assert s["distance"]["std"] == 0.0
