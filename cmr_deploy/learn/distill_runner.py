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

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.portable import portable_infos
from cmr_deploy.learn import runner, workers
from cmr_deploy.learn.distill import (
    TrainConfig,
    beta_at,
    learner_bf16,
    learner_compiled,
    learner_terms,
)
from cmr_deploy.learn.distill_rollout import Collector, worker_collector
from cmr_deploy.learn.layout import check_layout, layout, proportional
from cmr_deploy.learn.nn import checkpoint
from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig
from cmr_deploy.learn.storage import ChunkBuffer, Minibatch, Windows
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


def train(cfg: TrainConfig, resume: bool = False, echo=print) -> dict:
    """Run DAgger; write the checkpoint (and a resumable state every save_every iterations)."""
    cfg.check()
    check_layout(cfg)
    compiled = learner_compiled(cfg.compile, cfg.method, cfg.memory)  # a bad choice fails before anything starts
    if cfg.memory and cfg.method == "lcp" and cfg.gp_kind != "policy":
        raise CmrError("a student with memory takes LCP's penalty at its own actions only (gp_kind 'policy')")
    teacher_c = teacher_contract(cfg.teacher, cfg.teacher_contract)
    student_c = cmr_observation(teacher_c, history=cfg.history)
    torch.manual_seed(cfg.seed)
    model = ActorCritic(ArchConfig.from_contract(cfg.method, student_c, memory=cfg.memory))
    prior: dict = {}  # the init checkpoint's infos: earlier stages of the recipe
    if cfg.init:
        prior = _load_init(model, cfg.init, student_c)
    model.log_std.requires_grad_(False)  # distillation regresses the mean; std stays at its initial value
    # fused: one kernel over all parameters (0.9 ms per CMR step here against 2.0 for the per-tensor loop)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=cfg.lr, fused=True)
    out = Path(cfg.out)
    state_path = runner.state_path(out)
    it0, samples, wall0, history = 0, 0, 0.0, []
    if resume and state_path.is_file():
        st = runner.read_state(state_path, model, opt)
        it0, samples, wall0, history = st["iter"], st["samples"], st["wall_s"], st["history"]
        echo(f"resumed from {state_path} at iteration {it0}")
    progress = runner.Progress(cfg.method, cfg.iterations, cfg.log_every, cfg.save_every, cfg.minutes, echo, wall0,
                               history)  # fmt: skip
    plans, mine = layout(cfg)
    pipes, procs = start_workers(cfg)
    local = Collector(cfg, mine, model) if mine else None
    sizes = [sum(n for _, n in p) for p in plans + ([mine] if mine else [])]  # environments per buffer, as `results`
    T, D, A = cfg.steps, student_c.obs_dim, len(student_c.action_joints)
    cap = max(2, cfg.buffer_samples // (T * cfg.envs))  # chunks per buffer: the same span of iterations in each
    buffers = [ChunkBuffer(cap, T, n, D, A, cfg.memory) for n in sizes]
    minibatch = Minibatch(proportional(cfg.batch, sizes), D, A)  # rows per buffer, by its environments
    # with a memory, the imitation's windows of 2 x T steps, T of them with losses: cfg.batch rows
    windows = Windows(proportional(max(1, cfg.batch // T), sizes), T, D, A, cfg.memory) if cfg.memory else None
    rng = np.random.default_rng(cfg.seed)
    # pipelined, the learner shares the cores with the workers: one thread, no oversubscription
    torch.set_num_threads(1 if cfg.pipeline else max(1, os.cpu_count() or 1))
    bf16 = learner_bf16(cfg.precision)
    loss_terms = learner_terms(model, cfg, bf16, compiled)
    last_log, window = {}, []
    it = it0

    def request(k: int) -> bool:
        # the weights as one flat float32 array (parameters_to_vector order): it pickles as a plain
        # buffer (the CMR student's, there and loaded: 2.2 ms here, against 7.3 for a state dict)
        weights = torch.nn.utils.parameters_to_vector(model.parameters()).detach().numpy()
        for pipe in pipes:
            pipe.send((beta_at(k, cfg), weights))
        return bool(pipes)

    pending = False
    recent = {k: deque(maxlen=20) for k in ("worker", "local", "update")}  # keep_up's estimates: their medians
    try:
        pending = request(it0)
        for it in range(it0, cfg.iterations):
            beta = beta_at(it, cfg)
            t0 = time.perf_counter()
            own = [local.rollout(beta)] if local else []  # the learner's environments, beside the workers'
            t_local = time.perf_counter()
            results = [pipe.recv() for pipe in pipes] + own
            pending = False
            t1 = time.perf_counter()
            if cfg.pipeline and it + 1 < cfg.iterations:
                pending = request(it + 1)  # the next rollout runs during this update, with the weights before it
            t_sent = time.perf_counter()
            worker_s = max(r["worker_s"] for r in results[: len(pipes)] or results)
            if pipes:
                recent["worker"].append(worker_s)
                recent["local"].append(t_local - t0)
            keep_up = cfg.keep_up and pending and bool(recent["update"])
            est = {k: float(np.median(v)) for k, v in recent.items()} if keep_up else {}
            for buf, r in zip(buffers, results):
                buf.add(r)
            new = sum(r["s_a"].shape[0] * r["s_a"].shape[1] for r in results)
            samples += new
            model.train()
            logs = []
            ready = not cfg.memory or min(b.n for b in buffers) >= 2  # a window needs two chunks
            for u in range(cfg.updates if ready else 0):
                elapsed = time.perf_counter() - t_sent
                if keep_up and u and not another_update(elapsed, est["update"], est["worker"], est["local"]):
                    break
                t_u = time.perf_counter()
                batch = minibatch.fill(buffers, rng)  # written over the last one's arrays: its backward is done
                if windows is not None:
                    batch = {**batch, "win": windows.fill(buffers, rng)}
                terms = loss_terms(batch)
                opt.zero_grad()
                sum(terms.values()).backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
                opt.step()
                logs.append(terms)
                recent["update"].append(time.perf_counter() - t_u)
            if not cfg.pipeline and it + 1 < cfg.iterations:
                pending = request(it + 1)
            window.append((sum(r["falls"] for r in results), sum(r["episodes"] for r in results)))
            falls, eps = (sum(x) for x in zip(*window[-50:]))  # over the last 50 iterations
            last_log = {k: float(np.mean([float(lg[k].detach()) for lg in logs])) for k in (logs[0] if logs else ())}
            last_log.update(
                beta=beta,
                fall_rate=falls / eps if eps else float("nan"),
                track_err=float(np.mean([r["err"] for r in results])),
                local_s=t_local - t0,
                rollout_s=t1 - t_local,
                worker_s=worker_s,
                update_s=time.perf_counter() - t1,
                updates=len(logs),
            )
            if cfg.takeover > 0:  # the share of this iteration's steps the teacher's takeover executed
                last_log["takeover"] = sum(r["taken"] for r in results) / (cfg.steps * cfg.envs)
            # throughput of each phase alone: environment samples collected per second of rollout
            # (each collector's samples over its own rollout time, summed: the learner's own
            # environments (local_s) and the workers' (worker_s: the slowest's time)), training samples
            # (minibatch rows) consumed per second of update; rollout_s: the learner's wait for the workers
            last_log["collect_per_s"] = per_second(results, "worker_s")
            last_log["update_per_s"] = len(logs) * cfg.batch / max(last_log["update_s"], 1e-9)
            # the physics of the states training visits, as (a) of tools/bench/bench_train.py measures a replay's
            last_log["physics_per_s"] = per_second(results, "physics_s")
            progress.log(it, samples, last_log)
            if progress.state_due(it):
                _save_state(state_path, model, opt, student_c, it + 1, samples, progress.wall, progress.history, cfg)
            if progress.budget_spent(it):
                break
    finally:
        workers.stop(pipes, procs, pending)
    wall, history = progress.wall, progress.history
    infos = {
        "method": cfg.method,
        "iterations": it + 1,
        "samples": samples,
        "wall_s": round(wall, 1),
        "final": last_log,
        "config": dataclasses.asdict(cfg),
        "learner_precision": "bf16" if bf16 else "fp32",
        "learner_compiled": compiled,
        "command": " ".join(sys.argv),
        "history": json.dumps(history),
    }
    # all stages together: this run's samples plus those of the checkpoint it started from
    stages = list(
        prior.get("stages")
        or ([] if not prior else [{"command": prior.get("command", "?"), "samples": prior.get("samples", 0)}])
    )
    stages.append({"command": infos["command"], "samples": samples, "wall_s": infos["wall_s"]})
    infos["stages"] = stages
    infos["samples_total"] = int(sum(st["samples"] for st in stages))
    infos["recipe"] = cfg.recipe
    infos = portable_infos(infos)  # no folder of this machine in the artifact
    model.eval()
    checkpoint.save(out, model, student_c, None, it + 1, infos)
    _save_state(state_path, model, opt, student_c, it + 1, samples, wall, history, cfg)
    return infos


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
    if cmr.get("contract") != student_c.to_dict():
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
