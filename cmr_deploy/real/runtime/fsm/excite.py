"""excite: the excitation run's targets and gains (`runtime.excite`), indexed by the time since its start;
each segment's start printed and logged; its end is the state's `done`."""

from __future__ import annotations

import numpy as np


class ExciteDriver:
    def __init__(self, excitation, tick: float, echo):
        self.ex, self.tick, self.echo = excitation, tick, echo
        self.t_start, self.segment = 0.0, -1

    def enter(self, now: float) -> None:
        self.t_start, self.segment = now, -1

    def _index(self, now: float) -> int:
        return int((now - self.t_start) / self.tick)

    def done(self, now: float) -> str | None:
        return "excitation done" if self._index(now) >= self.ex.q.shape[0] else None

    def frame(self, now: float, log, zeros: np.ndarray) -> dict[str, np.ndarray]:
        """The excitation's frame for now (its last one past the end: the machine damps on `done` first)."""
        ex = self.ex
        k = min(self._index(now), ex.q.shape[0] - 1)
        i = int(ex.segment[k])
        if i != self.segment:
            self.segment, seg = i, ex.segments[i]
            self.echo(f"excitation: {seg.group or 'all'} {seg.name} ({seg.stop - seg.start:g} s)")
            if log is not None:
                log.event(kind="excite", group=seg.group, segment=seg.name, index=i)
        return {"q": ex.q[k], "dq": zeros, "kp": ex.kp[k], "kd": ex.kd[k], "tau": zeros}
