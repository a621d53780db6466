"""A run's timing and wire counts: percentiles of the loop's samples and the lines printed at its end."""

from __future__ import annotations

import sys

import numpy as np


def percentiles(x: list[float]) -> dict[str, float]:
    """p50, p99 and max of samples in s, as ms (NaN for none)."""
    a = np.asarray(x) * 1000.0
    if a.size == 0:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


def print_summary(out: dict, excite: bool, echo=print) -> None:
    """The summary's lines: the wire's counts, and for a policy run its timing."""
    if excite:  # no policy steps to time
        echo(f"LowState received {out['states_received']}, tick gaps {out['tick_gaps']}, repeats "
             f"{out['tick_repeats']}, bad CRC {out['crc_bad']}, malformed {out['malformed']}; LowCmd sent "
             f"{out['frames_sent']}")
        sys.stdout.flush()
        return
    lp, lat = out["loop_period_ms"], out["state_to_command_ms"]
    echo(f"loop period ms p50 {lp['p50']:.2f} p99 {lp['p99']:.2f} max {lp['max']:.2f}, overruns {out['overruns']}; "
         f"state-to-command ms p50 {lat['p50']:.2f} p99 {lat['p99']:.2f}; LowState received {out['states_received']}, "
         f"tick gaps {out['tick_gaps']}, repeats {out['tick_repeats']}, bad CRC {out['crc_bad']}, "
         f"malformed {out['malformed']}; LowCmd sent {out['frames_sent']}"
         + (f"; height maps used {out['maps_used']}" if "maps_used" in out else ""))
    echo(f"{out['scheduling']}; missed ticks {out['missed_ticks']} in {out['stalls']} stalls (longest "
         f"{out['stall_max_ms']:.1f} ms late), policy steps missed {out['policy_missed']}")
    pe, pc = out["period_error_ms"], out["policy_compute_ms"]
    echo(
        f"|period error| ms p50 {pe['p50']:.3f} p99 {pe['p99']:.3f} max {pe['max']:.2f}; policy step (observation, "
        f"ONNX call, safety, signed frame written) ms p50 {pc['p50']:.3f} p99 {pc['p99']:.3f} max {pc['max']:.2f}"
    )
    sys.stdout.flush()

