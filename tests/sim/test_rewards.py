"""Reward terms: each at its optimum where it should be, signs, air-time bookkeeping."""

from __future__ import annotations

import numpy as np

from cmr_deploy.sim.rewards import BASE_HEIGHT_TARGET, REWARD_WEIGHTS, AirTime, RewardInputs, reward, terms


def inputs(n=2, **kw):
    z = np.zeros
    base = dict(
        command=np.tile([0.5, 0.0, 0.2], (n, 1)),
        lin_vel=np.tile([0.5, 0.0, 0.0], (n, 1)),
        ang_vel=np.tile([0.0, 0.0, 0.2], (n, 1)),
        gravity=np.tile([0.0, 0.0, -1.0], (n, 1)),
        base_height=np.full(n, BASE_HEIGHT_TARGET),
        torque=z((n, 29)),
        qdot=z((n, 29)),
        action=z((n, 29)),
        last_action=z((n, 29)),
        first_contact=z((n, 2), bool),
        air_time=z((n, 2)),
        contact=np.ones((n, 2), bool),
        foot_height=z((n, 2)),
        foot_force_xy=z((n, 2)),
        foot_force_z=np.full((n, 2), 300.0),
        fell=z(n, bool),
    )
    base.update(kw)
    return RewardInputs(**base)


def test_perfect_tracking_upright_gives_the_tracking_rewards_only():
    t = terms(inputs())
    assert np.allclose(t["tracking_lin_vel"], 1.0)
    assert np.allclose(t["tracking_ang_vel"], 1.0)
    for k in ("lin_vel_z", "orientation", "base_height", "torques", "action_rate", "stumble", "termination"):
        assert np.allclose(t[k], 0.0), k
    r, parts = reward(inputs(), dt=0.02)
    assert np.allclose(r, 0.02 * (REWARD_WEIGHTS["tracking_lin_vel"] + REWARD_WEIGHTS["tracking_ang_vel"]))


def test_penalties_lower_the_reward():
    good, _ = reward(inputs(), 0.02)
    tilted = inputs(gravity=np.tile([0.3, 0.0, -0.95], (2, 1)))
    fell = inputs(fell=np.array([True, False]))
    edge = inputs(foot_force_xy=np.tile([2000.0, 0.0], (2, 1)))
    for bad in (tilted, fell, edge):
        r, _ = reward(bad, 0.02)
        assert r[0] < good[0]


def test_air_time_counts_swing_and_reports_touchdowns():
    at = AirTime(1, 2, dt=0.1)
    seq = [[True, True], [True, False], [True, False], [True, True]]
    firsts = []
    for c in seq:
        first, air = at.step(np.array([c]))
        firsts.append((first[0].tolist(), round(float(air[0, 1]), 6)))
    assert firsts[-1] == ([False, True], 0.3)  # the right foot was in the air 3 steps of 0.1 s


def test_feet_of_a_standing_g1_carry_its_weight(teacher_contract):
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.sensors import FootSensor
    from cmr_deploy.sim.terrain import make_terrain

    env = G1Env(teacher_contract, make_terrain("flat"), n=2)
    for _ in range(50):  # settle, holding the default pose
        env.step(np.zeros((2, env.n_actions)))
    feet = FootSensor(env.model).read(env.datas, env.terrain)
    weight = float(env.model.body_subtreemass[1]) * 9.81
    assert feet["contact"].all()
    assert np.allclose(feet["force_z"].sum(axis=1), weight, rtol=0.15)  # both feet hold the robot
    assert (feet["force_xy"] < 0.2 * feet["force_z"]).all() and (np.abs(feet["height"]) < 0.05).all()
