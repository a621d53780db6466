"""The rule a level of a check is judged by, decided sequentially: pass, fail, or not yet decided.

A level passes when both hold, fails when either is shown not to hold:
- falls <= 1 in 16 episodes, as Wald's sequential probability ratio test of a fall rate of 1/32 (H0)
  against 1/8 (H1), 1/16 their geometric middle; errors alpha = beta (0.1 by default, 0.2 for --quick);
- tracking_error_lin <= 1.25x the check's reference (its unperturbed run, or for noise cases the same
  terrain without noise), decided where the difference's two-standard-error interval excludes 0.
The rule is the envelope's (study.report.envelope: FALLS_OK, TRACK_OK), tested with a stated error
instead of read off a fixed number of episodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cmr_deploy.study.report.envelope import FALLS_OK, TRACK_OK

P0, P1 = FALLS_OK / 2, FALLS_OK * 2  # the SPRT's fall rates: acceptable (H0) and not (H1)
PASS, FAIL, OPEN = "pass", "fail", "not decided"


@dataclass(frozen=True)
class Level:
    """The episodes run at one level: falls and tracking errors (one per episode)."""

    falls: int
    tracking: tuple[float, ...]

    @property
    def n(self) -> int:
        return len(self.tracking)

    @property
    def track_mean(self) -> float:
        t = np.asarray(self.tracking, float)
        return float(np.nanmean(t)) if t.size else float("nan")

    @property
    def track_se(self) -> float:
        t = np.asarray(self.tracking, float)
        t = t[np.isfinite(t)]
        return float(t.std(ddof=1) / math.sqrt(t.size)) if t.size > 1 else float("inf")


def of_rows(rows: list[dict]) -> Level:
    """A Level from campaign rows (one per episode)."""
    return Level(sum(1 for r in rows if r["fall_rate"]), tuple(float(r["tracking_error_lin"]) for r in rows))


def falls_llr(k: int, n: int) -> float:
    """The SPRT's log likelihood ratio: k ln(P1/P0) + (n - k) ln((1 - P1)/(1 - P0))."""
    return k * math.log(P1 / P0) + (n - k) * math.log((1 - P1) / (1 - P0))


def falls_decision(k: int, n: int, alpha: float) -> str:
    """Wald's bounds at alpha = beta: fail at llr >= ln((1 - a)/a), pass at llr <= ln(a/(1 - a))."""
    llr, bound = falls_llr(k, n), math.log((1 - alpha) / alpha)
    return FAIL if llr >= bound else PASS if llr <= -bound else OPEN


def tracking_decision(level: Level, ref: Level | None) -> str:
    """mean - 1.25 mean_ref against 2 se = 2 sqrt(se^2 + 1.25^2 se_ref^2); no reference: pass."""
    if ref is None:
        return PASS
    d = level.track_mean - TRACK_OK * ref.track_mean
    se = math.sqrt(level.track_se**2 + (TRACK_OK * ref.track_se) ** 2)
    if not math.isfinite(d) or not math.isfinite(se):
        return OPEN
    return PASS if d + 2 * se < 0 else FAIL if d - 2 * se > 0 else OPEN


def decide(level: Level, ref: Level | None, alpha: float) -> str:
    """pass when falls and tracking pass, fail when either fails, else not decided."""
    parts = (falls_decision(level.falls, level.n, alpha), tracking_decision(level, ref))
    return FAIL if FAIL in parts else PASS if parts == (PASS, PASS) else OPEN


def clean_episodes_to_pass(alpha: float) -> int:
    """How many fall-free episodes the falls test needs to pass (said in the report)."""
    return math.ceil(math.log((1 - alpha) / alpha) / -math.log((1 - P1) / (1 - P0)))
