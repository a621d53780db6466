"""The command modes of a run's first and last seconds (stand, stop, turn, steps) and random mode's share
of zero commands: what each commands, step by step, and that a schedule without standing is unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from cmr_deploy.core.errors import CmrError
from cmr_deploy.policy.commands import COMMAND_MODES, CommandRanges, mode_schedule, sample_schedule

R = CommandRanges(vx=(-0.5, 1.0), vy=(-0.3, 0.3), yaw=(-0.4, 0.6))
N, PERIOD = 1000, 200  # 20 s at 50 Hz, a draw every 4 s


def rng():
    return np.random.default_rng(7)


def test_stand_is_zero_throughout():
    assert not mode_schedule("stand", rng(), N, PERIOD, R).any()


def test_stop_walks_at_the_fastest_forward_command_then_stops():
    s = mode_schedule("stop", rng(), N, PERIOD, R)
    assert (s[: N // 2, 0] == 1.0).all() and not s[: N // 2, 1:].any()
    assert not s[N // 2 :].any()


def test_turn_is_yaw_only_both_signs():
    s = mode_schedule("turn", rng(), N, PERIOD, R)
    assert not s[:, :2].any()
    assert (s[: N // 2, 2] == 0.6).all() and (s[N // 2 :, 2] == -0.4).all()


def test_steps_alternate_zero_and_a_draw():
    s = mode_schedule("steps", rng(), N, PERIOD, R)
    periods = s.reshape(N // PERIOD, PERIOD, 3)
    assert not periods[::2].any()  # even periods: the zero command
    assert all(np.abs(p).sum() > 0 and (p == p[0]).all() for p in periods[1::2])  # odd: one draw held
    lo, hi = R.as_array().T
    assert ((s >= lo) & (s <= hi)).all()


def test_random_without_standing_is_the_schedule_it_always_was():
    assert np.array_equal(mode_schedule("random", rng(), N, PERIOD, R), sample_schedule(rng(), N, PERIOD, R))


@pytest.mark.parametrize("share", [0.25, 0.5])
def test_a_share_of_zero_draws(share):
    """Over many draws the zero command's share is `share` (binomial, 5 standard deviations); the other draws
    are uniform ones, never zero."""
    s = sample_schedule(np.random.default_rng(3), 200 * 4000, 200, R, stand_share=share)
    draws = s[::200]
    zero = ~draws.any(axis=1)
    sd = np.sqrt(share * (1 - share) / len(draws))
    assert abs(zero.mean() - share) < 5 * sd
    assert (np.abs(draws[~zero]).sum(axis=1) > 0).all()
    assert not sample_schedule(np.random.default_rng(3), 1000, 200, R, stand_share=1.0).any()


def test_every_mode_is_known_and_an_unknown_one_is_refused():
    for m in COMMAND_MODES:
        if m != "forward":
            assert mode_schedule(m, rng(), N, PERIOD, R).shape == (N, 3)
    with pytest.raises(CmrError, match="--commands must be one of"):
        mode_schedule("dance", rng(), N, PERIOD, R)
