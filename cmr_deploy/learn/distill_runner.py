"""DAgger's loop (rsl_rl's runner): rollouts on every core, the aggregated dataset, the method's
updates, progress lines, resumable state and the checkpoint. The losses are `distill`'s; the rollouts
`distill_rollout`'s; the processes `workers`'."""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np
import torch

from cmr_deploy.core import contract as contract_mod
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.portable import portable_infos
from cmr_deploy.learn import runner, workers
from cmr_deploy.learn.distill import (
    TrainConfig,
    beta_at,
    learner_bf16,
    learner_compiled,
    learner_terms,
    loss_of,
)
from cmr_deploy.learn.distill_rollout import Collector, worker_collector
from cmr_deploy.learn.layout import check_layout, layout, proportional
from cmr_deploy.learn.nn import checkpoint
from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig
from cmr_deploy.learn.storage import ChunkBuffer, Minibatch, Sequences
from cmr_deploy.learn.student_contract import cmr_observation
from cmr_deploy.learn.teacher import teacher_contract


def start_workers(cfg: TrainConfig) -> tuple[list, list]:
    """Spawn the rollout processes (`workers.serve` over `worker_collector`), one per worker plan of
    `layout`; (pipes, processes)."""
    return workers.start(worker_collector, [(dataclasses.asdict(cfg), plan) for plan in layout(cfg)[0]])


def per_second(results: list[dict], seconds: str) -> float:
    """Samples per second of the collectors side by side: sum over them of samples / their `seconds`."""
    return sum(r["a_t"].shape[0] * r["a_t"].shape[1] / max(r[seconds], 1e-9) for r in results)


def another_update(elapsed_s: float, update_s: float, worker_s: float, local_s: float) -> bool:
    """keep_up's rule: one more minibatch still ends before the learner must start its own rollout
    for both sides to finish it together (times since the workers were sent the weights)."""
    # elapsed + update + local <= worker
    return elapsed_s + update_s + local_s <= worker_s


class DaggerRun:
    """One DAgger run (rsl_rl's runner): the student, its optimizer and the aggregated dataset; each
    iteration `collect` (the workers' rollouts and the learner's own), `update` (the method's minibatch
    steps), `log`; the checkpoint at the end (`finish`)."""

    def __init__(self, cfg: TrainConfig, resume: bool, echo):
        cfg.check()
        check_layout(cfg)
        self.compiled = learner_compiled(cfg.compile, cfg.method, cfg.memory)  # a bad choice fails before anything
        if cfg.memory and cfg.method == "lcp" and cfg.gp_kind != "policy":
            raise CmrError("a student with memory takes LCP's penalty at its own actions only (gp_kind 'policy')")
        self.cfg = cfg
        self.student_c = student_c = cmr_observation(teacher_contract(cfg.teacher, cfg.teacher_contract), cfg.history)
        torch.manual_seed(cfg.seed)
        self.model = model = ActorCritic(ArchConfig.from_contract(cfg.method, student_c, memory=cfg.memory))
        self.prior: dict = {}  # the init checkpoint's infos: earlier stages of the recipe
        if cfg.init:
            self.prior = _load_init(model, cfg.init, student_c)
        model.log_std.requires_grad_(False)  # distillation regresses the mean; std stays at its initial value
        # fused: one kernel over all parameters (0.9 ms per CMR step here against 2.0 for the per-tensor loop)
        self.opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr, fused=True)
        self.out = Path(cfg.out)
        self.state_path = runner.state_path(self.out)
        self.it0, self.samples, wall0, history = 0, 0, 0.0, []
        if resume and self.state_path.is_file():
            st = runner.read_state(self.state_path, model, self.opt)
            self.it0, self.samples, wall0, history = st["iter"], st["samples"], st["wall_s"], st["history"]
            echo(f"resumed from {self.state_path} at iteration {self.it0}")
        self.progress = runner.Progress(cfg.method, cfg.iterations, cfg.log_every, cfg.save_every, cfg.minutes, echo,
                                        wall0, history)
        plans, mine = layout(cfg)
        self.pipes, self.procs = start_workers(cfg)
        self.local = Collector(cfg, mine, model) if mine else None
        sizes = [sum(n for _, n in p) for p in plans + ([mine] if mine else [])]  # environments per buffer
        T, D, A = cfg.steps, student_c.obs_dim, len(student_c.action_joints)
        cap = max(2, cfg.buffer_samples // (T * cfg.envs))  # chunks per buffer: the same span of iterations in each
        self.buffers = [ChunkBuffer(cap, T, n, D, A, cfg.memory) for n in sizes]
        self.minibatch = Minibatch(proportional(cfg.batch, sizes), D, A)  # rows per buffer, by its environments
        # with a memory, the imitation's sequences of 2 x T steps, T of them with losses: cfg.batch rows
        rows = proportional(max(1, cfg.batch // T), sizes)
        self.sequences = Sequences(rows, T, D, A, cfg.memory) if cfg.memory else None
        self.rng = np.random.default_rng(cfg.seed)
        # pipelined, the learner shares the cores with the workers: one thread, no oversubscription
        torch.set_num_threads(1 if cfg.pipeline else max(1, os.cpu_count() or 1))
        self.bf16 = learner_bf16(cfg.precision)
        self.loss_terms = learner_terms(model, cfg, self.bf16, self.compiled)
        self.pending = False  # a rollout requested from the workers and not yet received
        self.recent = {k: deque(maxlen=20) for k in ("worker", "local", "update")}  # keep_up's estimates: medians
        self.falls_seen: list[tuple[int, int]] = []  # (falls, episodes) per iteration
        self.last_log: dict = {}

    def request(self, k: int) -> None:
        """The workers' rollout of iteration k, with the student's weights as they are now."""
        # the weights as one flat float32 array (parameters_to_vector order): it pickles as a plain
        # buffer (the CMR student's, there and loaded: 2.2 ms here, against 7.3 for a state dict)
        weights = torch.nn.utils.parameters_to_vector(self.model.parameters()).detach().numpy()
        for pipe in self.pipes:
            pipe.send((beta_at(k, self.cfg), weights))
        self.pending = bool(self.pipes)

    def collect(self, it: int) -> tuple[list[dict], dict]:
        """Iteration it's rollouts (the learner's own environments beside the workers') into the buffers,
        the next one requested when pipelined; (results, the phases' times)."""
        cfg, pipes = self.cfg, self.pipes
        t0 = time.perf_counter()
        own = [self.local.rollout(beta_at(it, cfg))] if self.local else []
        t_local = time.perf_counter()
        results = [pipe.recv() for pipe in pipes] + own
        self.pending = False
        t1 = time.perf_counter()
        if cfg.pipeline and it + 1 < cfg.iterations:
            self.request(it + 1)  # the next rollout runs during this update, with the weights before it
        times = {"t0": t0, "t_local": t_local, "t1": t1, "t_sent": time.perf_counter(),
                 "worker_s": max(r["worker_s"] for r in results[: len(pipes)] or results)}
        if pipes:
            self.recent["worker"].append(times["worker_s"])
            self.recent["local"].append(t_local - t0)
        for buf, r in zip(self.buffers, results):
            buf.add(r)
        self.samples += sum(r["s_a"].shape[0] * r["s_a"].shape[1] for r in results)
        return results, times

    def update(self, t_sent: float) -> list[dict]:
        """Up to cfg.updates minibatch steps of the method's loss (fewer under keep_up when another would
        make the workers wait); each step's loss terms."""
        cfg, recent = self.cfg, self.recent
        keep_up = cfg.keep_up and self.pending and bool(recent["update"])
        est = {k: float(np.median(v)) for k, v in recent.items()} if keep_up else {}
        self.model.train()
        logs = []
        ready = not cfg.memory or min(b.n for b in self.buffers) >= 2  # a sequence needs two chunks
        for u in range(cfg.updates if ready else 0):
            elapsed = time.perf_counter() - t_sent
            if keep_up and u and not another_update(elapsed, est["update"], est["worker"], est["local"]):
                break
            t_u = time.perf_counter()
            batch = self.minibatch.fill(self.buffers, self.rng)  # over the last one's arrays: its backward is done
            if self.sequences is not None:
                batch = {**batch, "seq": self.sequences.fill(self.buffers, self.rng)}
            terms = self.loss_terms(batch)
            self.opt.zero_grad()
            loss_of(terms).backward()
            torch.nn.utils.clip_grad_norm_(self.model.parameters(), 1.0)
            self.opt.step()
            logs.append(terms)
            recent["update"].append(time.perf_counter() - t_u)
        return logs

    def log(self, it: int, results: list[dict], logs: list[dict], times: dict) -> None:
        """The iteration's losses, falls, tracking and throughput: the progress line and its history."""
        cfg = self.cfg
        self.falls_seen.append((sum(r["falls"] for r in results), sum(r["episodes"] for r in results)))
        falls, eps = (sum(x) for x in zip(*self.falls_seen[-50:]))  # over the last 50 iterations
        last = {k: float(np.mean([float(lg[k].detach()) for lg in logs])) for k in (logs[0] if logs else ())}
        last.update(
            beta=beta_at(it, cfg),
            fall_rate=falls / eps if eps else float("nan"),
            track_err=float(np.mean([r["err"] for r in results])),
            local_s=times["t_local"] - times["t0"],
            rollout_s=times["t1"] - times["t_local"],
            worker_s=times["worker_s"],
            update_s=time.perf_counter() - times["t1"],
            updates=len(logs),
        )
        if cfg.takeover > 0:  # the share of this iteration's steps the teacher's takeover executed
            last["takeover"] = sum(r["taken"] for r in results) / (cfg.steps * cfg.envs)
        # throughput of each phase alone: environment samples collected per second of rollout
        # (each collector's samples over its own rollout time, summed: the learner's own
        # environments (local_s) and the workers' (worker_s: the slowest's time)), training samples
        # (minibatch rows) consumed per second of update; rollout_s: the learner's wait for the workers
        last["collect_per_s"] = per_second(results, "worker_s")
        last["update_per_s"] = len(logs) * cfg.batch / max(last["update_s"], 1e-9)
        # the physics of the states training visits, as (a) of tools/bench/bench_train.py measures a replay's
        last["physics_per_s"] = per_second(results, "physics_s")
        self.last_log = last
        self.progress.log(it, self.samples, last)

    def save_state(self, iterations: int) -> None:
        _save_state(self.state_path, self.model, self.opt, self.student_c, iterations, self.samples,
                    self.progress.wall, self.progress.history, self.cfg)

    def finish(self, iterations: int) -> dict:
        """The checkpoint (with its infos: this stage and the ones before it) and the last resumable state."""
        cfg = self.cfg
        infos = {
            "method": cfg.method,
            "iterations": iterations,
            "samples": self.samples,
            "wall_s": round(self.progress.wall, 1),
            "final": self.last_log,
            "config": dataclasses.asdict(cfg),
            "learner_precision": "bf16" if self.bf16 else "fp32",
            "learner_compiled": self.compiled,
            "command": " ".join(sys.argv),
            "history": json.dumps(self.progress.history),
        }
        # all stages together: this run's samples plus those of the checkpoint it started from
        prior = self.prior
        stages = list(
            prior.get("stages")
            or ([] if not prior else [{"command": prior.get("command", "?"), "samples": prior.get("samples", 0)}])
        )
        stages.append({"command": infos["command"], "samples": self.samples, "wall_s": infos["wall_s"]})
        infos["stages"] = stages
        infos["samples_total"] = int(sum(st["samples"] for st in stages))
        infos["recipe"] = cfg.recipe
        infos = portable_infos(infos)  # no folder of this machine in the artifact
        self.model.eval()
        checkpoint.save(self.out, self.model, self.student_c, None, iterations, infos)
        self.save_state(iterations)
        return infos


def train(cfg: TrainConfig, resume: bool = False, echo=print) -> dict:
    """Run DAgger; write the checkpoint (and a resumable state every save_every iterations)."""
    run = DaggerRun(cfg, resume, echo)
    it = run.it0
    try:
        run.request(run.it0)
        for it in range(run.it0, cfg.iterations):
            results, times = run.collect(it)
            logs = run.update(times["t_sent"])
            if not cfg.pipeline and it + 1 < cfg.iterations:
                run.request(it + 1)
            run.log(it, results, logs, times)
            if run.progress.state_due(it):
                run.save_state(it + 1)
            if run.progress.budget_spent(it):
                break
    finally:
        workers.stop(run.pipes, run.procs, run.pending)
    return run.finish(it + 1)


def _as_contract(d) -> dict | None:
    """A checkpoint's recorded contract as today's `to_dict` writes it (None when it is unreadable)."""
    try:
        return contract_mod.from_dict(d).to_dict()
    except (CmrError, TypeError, KeyError, ValueError):
        return None


def _load_init(model: ActorCritic, path: str, student_c) -> dict:
    """Copy the weights of a checkpoint of the same method and contract into `model` (fine-tuning);
    returns the checkpoint's infos."""
    if not Path(path).is_file():
        raise CmrError(f"--init: file not found: {path}")
    st = checkpoint.read(path)
    cmr = st.get("cmr") or {}
    found = (cmr.get("arch") or {}).get("method")
    if found != model.cfg.method:
        raise CmrError(f"--init {path}: method '{found}', expected '{model.cfg.method}'")
    # compared as contracts: a checkpoint written before a field existed lacks its key (the field's default)
    if _as_contract(cmr.get("contract")) != student_c.to_dict():
        raise CmrError(f"--init {path}: trained on another observation contract than this student's")
    state = st["model_state_dict"]
    arch = cmr.get("arch") or {}
    if model.cfg.memory and not arch.get("memory"):
        state = _widened(model, state)  # a feed-forward student gains a memory: the actor starts as it was
    try:
        model.load_state_dict(state)
    except (KeyError, RuntimeError) as e:
        raise CmrError(f"--init {path}: weights do not fit this student ({str(e).splitlines()[0]})") from None
    infos = st.get("infos")
    return infos if isinstance(infos, dict) else {}


def _widened(model: ActorCritic, state: dict) -> dict:
    """A feed-forward student's weights for `model` (the same with a memory): the actor's first layer
    gains zero columns for the GRU's state (so the student acts as before until it learns to use it),
    the GRU keeps its fresh initialisation."""
    own = model.state_dict()
    out = dict(state)
    w = state.get("actor.0.weight")
    if w is None or w.shape[1] + model.cfg.memory != own["actor.0.weight"].shape[1]:
        raise CmrError("--init: the feed-forward student's actor does not fit this student with memory")
    out["actor.0.weight"] = torch.cat([w, torch.zeros(w.shape[0], model.cfg.memory)], dim=1)
    for k, v in own.items():
        if k.startswith(("memory.", "memory_sel.")):
            out[k] = v
    return out


def _save_state(path, model, opt, contract, it, samples, wall, history, cfg) -> None:
    infos = {"samples": samples, "wall_s": wall, "history": json.dumps(history), "config": dataclasses.asdict(cfg)}
    infos = portable_infos(infos)
    checkpoint.save(path, model, contract, opt, it, infos)
