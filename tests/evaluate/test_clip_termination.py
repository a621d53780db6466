"""A tracking policy's own termination rule (evaluate.clip_termination): each criterion at its threshold,
for Isaac Lab's tracking task and holosoma's BadTracking."""

from __future__ import annotations

import numpy as np
import pytest

from cmr_deploy.evaluate.clip_termination import HOLOSOMA, ISAAC_LAB, end_errors, lost, rule_for

I3 = np.eye(3)


def roll(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def test_each_framework_has_its_rule():
    assert rule_for("Holosoma WBT") is HOLOSOMA
    assert rule_for("BeyondMimic") is ISAAC_LAB and rule_for(None) is ISAAC_LAB


@pytest.mark.parametrize("rule", [ISAAC_LAB, HOLOSOMA])
def test_within_every_threshold_the_episode_goes_on(rule):
    assert lost(rule, 0.2, roll(0.3), I3, np.full((4, 3), 0.1)) is None


def test_the_anchors_height_against_each_rules_bound():
    assert "height 0.30 m off (> 0.25 m" in lost(ISAAC_LAB, -0.3, I3, I3, None)
    assert lost(HOLOSOMA, -0.3, I3, I3, None) is None  # within holosoma's 0.5 m
    assert "height 0.60 m off (> 0.5 m" in lost(HOLOSOMA, 0.6, I3, I3, None)


def test_end_bodies_isaac_lab_by_height_holosoma_by_distance():
    ends = np.zeros((4, 3))
    ends[2] = (0.3, 0.0, 0.0)
    assert lost(ISAAC_LAB, 0.0, I3, I3, ends) is None  # off sideways only
    assert "end body 0.30 m off" in lost(HOLOSOMA, 0.0, I3, I3, ends)
    ends[2] = (0.0, 0.0, 0.26)
    assert "end body 0.26 m off" in lost(ISAAC_LAB, 0.0, I3, I3, ends)


def test_end_errors_place_the_reference_at_the_robots_anchor_and_heading():
    """A robot 2 m from the clip's path, turned 90 degrees, its wrist where the clip's is relative to the
    anchor: no error (the drift is not a lost body); its heights are the clip's shifted by the start's."""
    head = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # Rz(90 deg)
    ref_anchor, ref_wrist = np.array([0.0, 0.0, 1.0]), np.array([[0.3, 0.0, 0.9]])
    x_anchor = np.array([2.0, 0.0, 1.02])
    x_wrist = x_anchor + np.array([0.0, 0.3, -0.1])
    e = end_errors(x_wrist[None], x_anchor, ref_wrist, ref_anchor, head, dz=0.02)
    np.testing.assert_allclose(e, 0.0, atol=1e-12)


@pytest.mark.parametrize("rule", [ISAAC_LAB, HOLOSOMA])
def test_a_tilt_apart_from_the_references_ends_it_past_gravitys_bound(rule):
    # gravity's z in a frame rolled by a is -cos(a): apart by 1 - cos(a), 0.8 at a = 1.37 rad
    assert lost(rule, 0.0, roll(1.3), I3, None) is None
    assert "gravity's z" in lost(rule, 0.0, roll(1.45), I3, None)
    assert lost(rule, 0.0, roll(1.45), roll(1.45), None) is None  # the clip leans as far: on track
