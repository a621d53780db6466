"""Progress of long work on stderr (tqdm): a live line on a terminal, a plain line every 10 s otherwise."""

from __future__ import annotations

import sys

from tqdm import tqdm

PLAIN_INTERVAL = 10.0  # s between plain progress lines when stderr is not a terminal


class _Lines:
    """A stream for tqdm that turns its carriage-return redraws into one plain line each."""

    def __init__(self, stream):
        self.stream = stream

    def write(self, s: str) -> None:
        s = s.strip("\r\n")
        if s:
            self.stream.write(s + "\n")

    def flush(self) -> None:
        self.stream.flush()


class _PerMinute(tqdm):
    """tqdm with the rate per minute (`rate_min`) for the bar format."""

    @property
    def format_dict(self):
        d = super().format_dict
        rate = d["rate"] if d["rate"] else (d["n"] / d["elapsed"] if d["elapsed"] else 0.0)
        d["rate_min"] = f"{60.0 * rate:.1f}"
        return d


def bar(total: int, what: str = "episodes", enabled: bool = True) -> tqdm:
    """A progress bar over `total` items: done / total, items per minute and ETA."""
    live = sys.stderr.isatty()
    return _PerMinute(
        total=total,
        desc=what,
        file=sys.stderr if live else _Lines(sys.stderr),
        mininterval=0.5 if live else PLAIN_INTERVAL,
        maxinterval=PLAIN_INTERVAL,
        disable=not enabled,
        dynamic_ncols=live,
        bar_format="{desc}: {n_fmt}/{total_fmt} ({percentage:3.0f}%) | {rate_min} " + what + "/min"
        " | elapsed {elapsed}, ETA {remaining}",
    )
