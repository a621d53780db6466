"""Rollout worker processes, the same for both trainers: each holds one collector (built in the worker
from picklable arguments) and answers every request on its pipe with `collector.rollout(*request)`;
None ends it. Spawned (not forked), one torch thread each: one process per core."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable

import torch


def serve(conn, make: Callable, args: tuple) -> None:
    """The worker process: build the collector, then one rollout per request until None arrives."""
    torch.set_num_threads(1)
    collector = make(*args)
    while (msg := conn.recv()) is not None:
        conn.send(collector.rollout(*msg))


def start(make: Callable, args: list[tuple]) -> tuple[list, list]:
    """One worker per entry of `args` (`make` must be a module-level function); (pipes, processes)."""
    ctx = mp.get_context("spawn")
    pipes, procs = [], []
    for a in args:
        here, there = ctx.Pipe()
        p = ctx.Process(target=serve, args=(there, make, a), daemon=True)
        p.start()
        pipes.append(here)
        procs.append(p)
    return pipes, procs


def stop(pipes: list, procs: list, pending: bool = False) -> None:
    """Ask every rollout process to exit (taking a rollout still in flight first, so none blocks on
    sending it) and wait for them."""
    for pipe in pipes:
        try:
            if pending and pipe.poll(60):
                pipe.recv()
            pipe.send(None)
        except (BrokenPipeError, OSError):
            pass
    for p in procs:
        p.join(timeout=10)
