"""The edge of a check's grid, found by bisection instead of running every level.

Levels are ordered away from nominal and assumed monotone (a level past a failing one fails too). The
required level is probed first (it decides the check's verdict), then the interval between the farthest
level shown to pass (`lo`, -1: none, the nominal) and the nearest one that did not (`hi`, len(levels):
past the grid) is halved until they are neighbours. A level left not decided at the episode cap counts
as not passing (the margin never rests on it) and is reported as such.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from cmr_deploy.study.verdict.rule import OPEN, PASS


@dataclass
class Search:
    n_levels: int
    required: int
    lo: int = -1
    hi: int = -1
    decided: dict[int, str] = field(default_factory=dict)  # level index -> pass / fail / not decided

    def __post_init__(self):
        self.hi = self.n_levels

    def next(self) -> int | None:
        """The level to probe next, None when the edge is found."""
        if self.required not in self.decided:
            return self.required
        if self.hi - self.lo <= 1:
            return None
        return (self.lo + self.hi) // 2

    def tell(self, index: int, decision: str) -> None:
        self.decided[index] = decision
        if decision == PASS:
            self.lo = max(self.lo, index)
            self.hi = max(self.hi, self.lo + 1)
        else:
            self.hi = min(self.hi, index)
            self.lo = min(self.lo, self.hi - 1)

    @property
    def verdict(self) -> str:
        return self.decided.get(self.required, OPEN)

    def margin(self) -> tuple[int, int]:
        """(lo, hi): the edge lies past level lo (-1: the nominal) and at or before level hi (n: past the grid)."""
        return self.lo, self.hi
