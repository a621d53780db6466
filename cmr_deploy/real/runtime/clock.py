"""Time on the robot path: a deadline that never catches up (`Ticker`), and the robot's tick on the local
clock (`TickClock`), so that a sample's age is the robot's word, not the time it happened to be taken.

Both take the clock's readings as arguments (s, monotonic): the loop passes time.monotonic(), tests a
fake clock."""

from __future__ import annotations

import math

DRIFT = 0.9  # s per s the tick's offset may grow: a robot clock, or an emulator's physics, at a tenth of real time


class Ticker:
    """Deadlines every `period` s from `t0`. Late by more than a period, it skips the ticks it missed
    (counted, with the stall's length) rather than running them in a burst, as ros2_control's sleeping
    policy and unitree_sdk2's timerfd thread do; and a deadline never comes sooner than MIN_GAP periods
    after the tick before it ended (a policy tick that waited for a fresh state and ran the policy ends
    late in its period: the next frame still keeps its distance)."""

    MIN_GAP = 0.5  # periods

    def __init__(self, t0: float, period: float):
        self.t0, self.period, self.k = t0, period, 0
        self.missed = 0  # ticks skipped in all
        self.stalls: list[float] = []  # s each stall lasted past its deadline (one entry per skip)

    def next(self, now: float) -> float:
        """The next deadline after the tick that ended (its frame sent) at `now`: the next period's, or, more
        than a period late, the first one after now (the missed ones skipped); at least MIN_GAP periods on."""
        self.k += 1
        late = now - (self.t0 + self.k * self.period)
        if late > self.period:  # the first deadline after now next; those before it are missed
            skip = math.floor(late / self.period) + 1
            self.k += skip
            self.missed += skip
            self.stalls.append(late)
        return max(self.t0 + self.k * self.period, now + self.MIN_GAP * self.period)


class TickClock:
    """The robot's tick (ms) mapped to the local clock: the robot made a sample at tick / 1000 + offset,
    the offset being the smallest receipt - tick / 1000 seen (the fastest delivery), allowed to grow by
    DRIFT per s so that it follows a robot clock slower than ours (cmr-robot-sim on a busy machine runs
    its physics, and so its tick, below real time: at times under half of it). A sample made well before
    the one taken before it (delivered late, or out of order) is then as old as its tick says, less DRIFT
    of the time between the two; a stall of the loop itself is the loop's to see (`loop.py`: a fault)."""

    def __init__(self):
        self.offset: float | None = None
        self.t_last = 0.0
        self.ticks = 0  # the robot's tick, unwrapped (ms)
        self.raw: int | None = None

    def _unwrap(self, tick: int) -> int:
        if self.raw is not None:
            self.ticks += (tick - self.raw) % 2**32  # the robot's uint32 ms counter wraps after 49.7 days
        else:
            self.ticks = tick
        self.raw = tick
        return self.ticks

    def observe(self, tick: int, t_receipt: float) -> None:
        """A new sample's tick and the local time it was received (s)."""
        gap = t_receipt - self._unwrap(tick) / 1000.0
        if self.offset is None:
            self.offset = gap
        else:
            self.offset = min(self.offset + DRIFT * max(t_receipt - self.t_last, 0.0), gap)
        self.t_last = t_receipt

    def age(self, now: float) -> float:
        """s since the robot made the newest observed sample (0 before any)."""
        if self.offset is None:
            return 0.0
        return now - (self.ticks / 1000.0 + self.offset)
