"""What both trainers' loops share (rsl_rl's runner scaffolding): the resumable state beside the
checkpoint, the progress line and its history, the state's cadence, the wall-clock budget. DAgger
(`distill_runner`) and PPO (`finetune_runner`) each keep only their collect and update steps."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from cmr_deploy.learn.nn import checkpoint


def state_path(out: str | Path) -> Path:
    """The resumable state written beside a checkpoint (model, optimizer, iteration, history)."""
    return Path(out).with_suffix(".state.pt")


def read_state(path: Path, model, opt) -> dict:
    """Load a resumable state into model and optimizer; its iteration and infos (history decoded)."""
    st = checkpoint.read(path)
    model.load_state_dict(st["model_state_dict"])
    opt.load_state_dict(st["optimizer_state_dict"])
    infos = dict(st["infos"])
    infos["history"] = json.loads(infos["history"])
    return {"iter": st["iter"], **infos}


@dataclass
class Progress:
    """The loop's account of itself: one line every `log_every` iterations (and the last), the history
    those lines make, whether a state is due, whether the budget is spent."""

    tag: str  # the line's prefix: the method, or "ppo"
    iterations: int
    log_every: int
    save_every: int
    minutes: float  # 0: no budget
    echo: Callable[[str], None] = print
    wall0: float = 0.0  # seconds already spent (a resumed run)
    history: list = field(default_factory=list)

    def __post_init__(self):
        self.t_start = time.time() - self.wall0

    @property
    def wall(self) -> float:
        return time.time() - self.t_start

    def log(self, it: int, samples: int, last: dict) -> None:
        """History row and progress line at iteration `it` (0-based) when one is due."""
        if it % self.log_every != 0 and it != self.iterations - 1:
            return
        wall = self.wall
        self.history.append({"iter": it, "samples": samples, "wall_s": round(wall, 1), **last})
        line = " ".join(f"{k} {v:.4g}" for k, v in last.items())
        rate = samples / max(wall, 1e-9)
        self.echo(f"[{self.tag}] it {it + 1}/{self.iterations} samples {samples} {rate:.0f}/s {line}")

    def state_due(self, it: int) -> bool:
        return bool(self.save_every) and (it + 1) % self.save_every == 0

    def budget_spent(self, it: int) -> bool:
        """True (and one line) once the run has used its minutes."""
        if self.minutes and self.wall > self.minutes * 60:
            self.echo(f"[{self.tag}] time budget of {self.minutes} min reached at iteration {it + 1}")
            return True
        return False
