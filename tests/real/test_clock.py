"""The loop's time on a fake clock: the deadline skips what a stall missed (never a burst), and a sample's
age is its tick's, not the time it happened to be taken."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from cmr_deploy.real.runtime.clock import DRIFT, TickClock, Ticker

TICK = 0.002


@settings(max_examples=200, deadline=None)
@given(stalls=st.lists(st.floats(0.0, 0.5), min_size=1, max_size=50))
def test_the_deadline_never_catches_up(stalls):
    """However long each tick's work took, the next deadline lies within a period after the tick: what a
    stall missed is skipped and counted, never run as a burst of frames."""
    t = Ticker(0.0, TICK)
    now = 0.0
    for work in stalls:
        now += work  # the tick's work, or a stall
        deadline = t.next(now)
        assert deadline - now <= TICK + 1e-12  # never further than a period ahead
        assert deadline - now >= Ticker.MIN_GAP * TICK - 1e-12  # nor sooner than half a period: no burst
        now = deadline  # the loop sleeps to it
    assert t.missed >= len(t.stalls) and all(s > TICK for s in t.stalls)


def test_a_short_stall_is_one_counted_miss_and_a_long_one_its_length():
    t = Ticker(0.0, TICK)
    assert t.next(0.0005) == TICK and t.missed == 0  # on time
    assert round(t.next(TICK + 0.030), 9) == 0.034  # 28 ms past the next deadline: the first after now
    assert t.missed == 15 and len(t.stalls) == 1 and round(t.stalls[0], 6) == 0.028
    assert round(t.next(0.0345), 9) == 0.036 and len(t.stalls) == 1  # back on time
    assert round(t.next(0.0375), 9) == 0.0385  # a tick that ended 1.5 ms late: the next half a period on


def test_a_sample_is_as_old_as_its_tick_says():
    c = TickClock()
    for k in range(500):  # 1 s of LowState every 2 ms, delivered 0.3-0.8 ms after it was made
        c.observe(1000 + 2 * k, 5.0 + 0.002 * k + 0.0003 + 0.0005 * (k % 2))
    t = 5.0 + 0.002 * 499 + 0.0008
    assert c.age(t) < 0.001  # the newest, as it is received: fresh
    c.observe(1000 + 2 * 500, t + 0.002)  # on time
    c.observe(1000 + 2 * 501, t + 0.004 + 0.2)  # the next one delivered 200 ms late (a congested link)
    assert c.age(t + 0.204) > 0.2 - DRIFT * 0.202 - 1e-6 > 0.01  # 200 ms late, less the drift allowed since the last
    late = TickClock()
    for k in range(500):
        late.observe(2 * k, 0.002 * k)
    late.observe(2 * 500, 0.002 * 500 + 0.002 + 0.15)  # the first after a 150 ms pause of the wire: 150 ms late
    assert late.age(0.002 * 500 + 0.152) > 0.01


def test_a_robot_clock_slower_than_ours_is_not_read_as_stale():
    c = TickClock()
    t = 100.0
    for k in range(20000):  # 40 s of a robot whose tick (or an emulator's physics) runs at 0.15 of real time
        t += 0.002 / 0.15
        c.observe((2 * k) & 0xFFFFFFFF, t)
        assert c.age(t) < 0.02
    c2 = TickClock()
    c2.observe(2**32 - 2, 1.0)
    c2.observe(0, 1.002)  # the robot's uint32 ms counter wrapped
    assert abs(c2.age(1.002)) < 1e-9
