"""cmr-train --smoke for every method: one short DAgger iteration through the real env, teacher and losses."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess
import sys

import pytest
from hypothesis import given
from hypothesis import strategies as st
from support import need

from cmr_deploy.learn.student_contract import cmr_observation

pytest.importorskip("torch")


@pytest.mark.process
@pytest.mark.parametrize("method", ["cmr", "him", "lcp", "naive"])
def test_smoke_iteration_writes_a_loadable_checkpoint(method, tmp_path, teacher_onnx):
    from cmr_deploy.learn.nn.checkpoint import load_any, read

    out = tmp_path / f"{method}.pt"
    cmd = [
        sys.executable,
        "-c",
        "from cmr_deploy.cli.train import main; main()",
        "--smoke",
        "--method",
        method,
        "--out",
        str(out),
        "--teacher",
        str(teacher_onnx),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"[{method}] it 1/1" in r.stderr and "imitation" in r.stderr
    model, contract, kind = load_any(out)
    assert kind == f"cmr-deploy {method}" and contract.obs_dim == 709
    infos = read(out)["infos"]
    assert infos["samples"] == 8 and infos["iterations"] == 1
    assert out.with_suffix(".state.pt").is_file()  # resumable state


@pytest.mark.process
def test_bad_teacher_path(tmp_path):
    cmd = [
        sys.executable,
        "-c",
        "from cmr_deploy.cli.train import main; main()",
        "--smoke",
        "--out",
        str(tmp_path / "x.pt"),
        "--teacher",
        str(tmp_path / "missing.onnx"),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "file not found" in r.stderr and "Traceback" not in r.stderr


def _student(method: str):
    from cmr_deploy.core import contract as C
    from cmr_deploy.learn.config import DEFAULT_TEACHER_CONTRACT
    from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig

    student = cmr_observation(C.load_toml(DEFAULT_TEACHER_CONTRACT), history=6)
    return ActorCritic(ArchConfig.from_contract(method, student)), student


def test_stages_add_up_to_samples_total(tmp_path, teacher_onnx):
    """A fine-tuning stage's checkpoint records its recipe, both stages' commands and their samples together."""
    from cmr_deploy.learn.distill import smoke_config
    from cmr_deploy.learn.distill_runner import train
    from cmr_deploy.learn.nn.checkpoint import read

    one = smoke_config(str(tmp_path / "one.pt"), "naive")
    one.teacher, one.recipe = str(teacher_onnx), "r1"
    train(one, echo=lambda s: None)
    two = smoke_config(str(tmp_path / "two.pt"), "naive")
    two.teacher, two.recipe, two.init = str(teacher_onnx), "r1", one.out
    train(two, echo=lambda s: None)
    infos = read(tmp_path / "two.pt")["infos"]
    assert infos["recipe"] == "r1" and len(infos["stages"]) == 2
    assert infos["samples_total"] == 2 * infos["samples"] == 16


def test_init_copies_the_weights_and_refuses_another_method(tmp_path):
    import torch

    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.learn.distill_runner import _load_init
    from cmr_deploy.learn.nn import checkpoint

    torch.manual_seed(1)
    a, student = _student("cmr")
    checkpoint.save(tmp_path / "a.pt", a, student, None, 1, {})
    torch.manual_seed(2)
    b, _ = _student("cmr")
    _load_init(b, str(tmp_path / "a.pt"), student)
    for (k, va), vb in zip(a.state_dict().items(), b.state_dict().values()):
        assert torch.equal(va, vb), k
    c, _ = _student("naive")
    with pytest.raises(CmrError, match="method 'cmr', expected 'naive'"):
        _load_init(c, str(tmp_path / "a.pt"), student)
    with pytest.raises(CmrError, match="file not found"):
        _load_init(c, str(tmp_path / "missing.pt"), student)
    other = dataclasses.replace(student, kp=[k * 2 for k in student.kp])
    with pytest.raises(CmrError, match="another observation contract"):
        _load_init(b, str(tmp_path / "a.pt"), other)


def test_init_reads_a_checkpoint_written_before_a_contract_field_existed(tmp_path):
    """A checkpoint whose recorded contract lacks keys added later (commands, action_offset: None by default)
    fine-tunes as the same contract, as the shipped students' do (cmr-train --init refused them)."""
    import torch

    from cmr_deploy.learn.distill_runner import _load_init
    from cmr_deploy.learn.nn import checkpoint

    a, student = _student("cmr")
    checkpoint.save(tmp_path / "a.pt", a, student, None, 1, {})
    st = torch.load(tmp_path / "a.pt", weights_only=False)
    for key in ("commands", "action_offset"):
        assert st["cmr"]["contract"].pop(key) is None
    torch.save(st, tmp_path / "old.pt")
    b, _ = _student("cmr")
    _load_init(b, str(tmp_path / "old.pt"), student)
    assert all(torch.equal(va, vb) for va, vb in zip(a.state_dict().values(), b.state_dict().values()))


def test_proprioceptive_training_noise_is_drawn_per_episode():
    from cmr_deploy.core import contract as C
    from cmr_deploy.learn.config import DEFAULT_TEACHER_CONTRACT, TrainConfig
    from cmr_deploy.learn.distill_rollout import DistillGroup as _Group

    teacher = C.load_toml(DEFAULT_TEACHER_CONTRACT)
    student = cmr_observation(teacher, history=6)
    paper = _Group(TrainConfig(episode_s=1.0), student, teacher, 0, 2, "flat")
    assert paper.env.noise.cfg.alpha_proprio == 0.0 and paper.env.noise.cfg.alpha_percept == 1.0
    group = _Group(TrainConfig(episode_s=1.0, train_alpha_proprio_max=2.0), student, teacher, 0, 2, "flat")
    levels = []
    for _ in range(10):
        for i in range(2):
            group.reset(i)
        levels.extend(group.env.noise.proprio_gain * group.env.noise.cfg.alpha_proprio)
        assert group.env.noise.cfg.alpha_percept == 1.0
    assert 0.0 <= min(levels) and max(levels) <= 2.0 and len(set(levels)) == 20
    imu = _Group(
        TrainConfig(episode_s=1.0, train_alpha_proprio_max=2.0, train_noise_terms=("base_ang_vel",)),
        student, teacher, 0, 2, "flat",
    )
    assert imu.env.noise.cfg.proprio_terms == ("base_ang_vel",)


@pytest.mark.parametrize("method", ["cmr", "him", "lcp", "naive"])
def test_bf16_learner_gives_the_fp32_losses_and_gradient(method):
    """The learner's bf16 autocast (--precision bf16) on one minibatch: every loss term within 3 % of
    fp32's and the gradient pointing the same way (cosine > 0.99), LCP's double backward included."""
    import torch

    from cmr_deploy.learn.config import TrainConfig
    from cmr_deploy.learn.distill import method_loss

    torch.manual_seed(0)
    model, student = _student(method)
    cfg = TrainConfig(method=method, gp_weight=1e-3)
    g = torch.Generator().manual_seed(1)
    b = {k: torch.randn(256, student.obs_dim, generator=g) for k in ("s", "s2", "s_next", "s2_next")}
    b["a"], b["v"] = 0.3 * torch.randn(256, 29, generator=g), torch.randn(256, 3, generator=g)
    out = {}
    for bf16 in (False, True):
        torch.manual_seed(2)  # LCP's penalty samples actions: the same draws for both
        model.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            loss, terms = method_loss(model, b, cfg)
        loss.backward()
        grad = torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None])
        out[bf16] = (terms, grad)
    (t32, g32), (t16, g16) = out[False], out[True]
    for k in t32:
        assert t16[k] == pytest.approx(t32[k], rel=0.03), k
    assert float(torch.nn.functional.cosine_similarity(g32, g16, dim=0)) > 0.99


def test_layouts_keep_the_groups_and_the_terrain_shares():
    """The learner stepping groups itself moves those groups, not their environments: the same
    (group index, size) pairs in the default layout (the learner's 32 on flat ground, one worker of
    32 on uneven) as in two workers of 32, each of which interleaves the terrains; every layout
    keeps each terrain on half the environments; minibatch rows follow each buffer's share."""
    from collections import Counter

    from cmr_deploy.learn.config import TrainConfig
    from cmr_deploy.learn.layout import group_terrains, layout, proportional

    def groups(cfg):
        workers, mine = layout(cfg)
        return sorted(g for plan in [*workers, mine] for g in plan), [sum(n for _, n in p) for p in [*workers, mine]]

    default, sizes = groups(TrainConfig())
    assert sizes == [32, 32] and default == [(0, 16), (1, 16), (2, 16), (3, 16)]
    assert layout(TrainConfig())[1] == [(0, 16), (1, 16)]
    assert group_terrains(TrainConfig()) == ["flat", "flat", "uneven", "uneven"]
    two = TrainConfig(workers=2, learner_envs=0)
    assert groups(two) == (default, [32, 32, 0])
    assert group_terrains(two) == ["flat", "uneven"] * 2  # each worker one flat and one uneven group
    assert groups(TrainConfig(workers=0, learner_envs=64))[1] == [64]
    for cfg in [TrainConfig(), two, TrainConfig(learner_envs=16), TrainConfig(group=8, learner_envs=24),
                TrainConfig(envs=96, workers=2, terrains=["flat", "uneven", "stairs_up"])]:
        workers, mine = layout(cfg)
        envs = Counter()
        for (_, n), name in zip([g for p in [mine, *workers] for g in p], group_terrains(cfg)):
            envs[name] += n
        assert sorted(envs.values()) == [cfg.envs // len(cfg.terrains)] * len(cfg.terrains), (cfg, envs)
    assert proportional(512, [48, 16]) == [384, 128] and proportional(512, [32, 32]) == [256, 256]


@given(st.integers(1, 4096), st.lists(st.integers(1, 512), min_size=1, max_size=8))
def test_proportional_shares_sum_and_stay_within_one_row(total, weights):
    from cmr_deploy.learn.layout import proportional

    out = proportional(total, weights)
    assert sum(out) == total
    assert all(abs(k - total * w / sum(weights)) < 1 for k, w in zip(out, weights))


def test_minibatch_pairs_stay_inside_episodes_and_fill_every_row():
    """Sampled (s_t, s_t+1) pairs never cross an episode end, even where most steps end one (more
    candidates are drawn until every row is filled), and each buffer fills only its own rows."""
    import numpy as np

    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.learn.storage import ChunkBuffer, Minibatch

    rng = np.random.default_rng(0)
    T, D, A = 6, 5, 2
    bufs = [ChunkBuffer(4, T, E, D, A) for E in (3, 1)]
    for buf in bufs:
        E = buf.done.shape[2]
        for _ in range(4):
            s = rng.normal(size=(T, E, D)).astype(np.float32)
            buf.add({"s_a": s, "s_b": s + 100, "a_t": s[..., :A], "v": s[..., :3], "done": rng.random((T, E)) < 0.8})
    mb = Minibatch([30, 10], D, A)
    b = {k: v.numpy() for k, v in mb.fill(bufs, rng).items()}
    for buf, rows in zip(bufs, (slice(0, 30), slice(30, 40))):
        flat_s, flat_done = buf.s_a.reshape(-1, D), buf.done.reshape(-1)
        at = [int(np.flatnonzero((flat_s == x).all(axis=1))[0]) for x in b["s"][rows]]  # each row's s_t
        E = buf.done.shape[2]
        assert not flat_done[at].any()  # s_t does not end its episode: s_t+1 follows it
        assert np.array_equal(b["s_next"][rows], flat_s[np.array(at) + E])
        assert np.array_equal(b["s2"][rows], b["s"][rows] + 100) and np.array_equal(b["a"][rows], b["s"][rows][:, :A])
    ended = ChunkBuffer(2, T, 1, D, A)  # every step ends an episode: no pair to draw, an error instead of a hang
    zeros = {k: np.zeros((T, 1, w)) for k, w in (("s_a", D), ("s_b", D), ("a_t", A), ("v", 3))}
    ended.add({**zeros, "done": np.ones((T, 1), bool)})
    with pytest.raises(CmrError, match="no step of the buffer continues its episode"):
        Minibatch([4], D, A).fill([ended], rng)


@given(
    st.floats(0, 1),
    st.floats(1e-4, 1),
    st.floats(1e-4, 1),
    st.floats(0, 1),
)
def test_keep_up_adds_an_update_only_while_it_ends_before_the_workers(elapsed, update, worker, local):
    from cmr_deploy.learn.distill_runner import another_update

    assert another_update(elapsed, update, worker, local) == (elapsed + update + local <= worker)
    assert not another_update(worker, update, worker, local)  # the workers are done: no more
    assert another_update(0.0, update, update + local, local)  # exactly fits


@pytest.mark.parametrize("keep_up, fits, want", [(False, False, [3, 3, 3, 3]), (True, False, [3, 1, 1, 3]),
                                                 (True, True, [3, 3, 3, 3])])
def test_keep_up_stops_the_updates_when_the_workers_would_wait(keep_up, fits, want, tmp_path, teacher_onnx,
                                                                monkeypatch):
    """With keep_up, after the first iteration (nothing timed yet) the learner does one update and then
    only those another_update allows, except in the last (no rollout in flight to wait for); without it
    always --updates; the count is logged."""
    from cmr_deploy.learn import distill, distill_runner

    monkeypatch.setattr(distill_runner, "another_update", lambda *a: fits)
    cfg = dataclasses.replace(distill.smoke_config(str(tmp_path / "k.pt")), iterations=4, updates=3, keep_up=keep_up)
    cfg.teacher = str(teacher_onnx)
    infos = distill_runner.train(cfg, echo=lambda s: None)
    assert [h["updates"] for h in json.loads(infos["history"])] == want


def test_a_workers_student_copy_acts_as_the_learners():
    """The weights go to the workers as one flat vector: the copy they load acts bit for bit as the learner's."""
    import torch

    torch.manual_seed(3)
    learner, student = _student("cmr")
    torch.manual_seed(4)
    copy, _ = _student("cmr")
    vec = torch.nn.utils.parameters_to_vector(learner.parameters()).detach().numpy().copy()
    torch.nn.utils.vector_to_parameters(torch.from_numpy(vec), copy.parameters())
    obs = torch.randn(5, student.obs_dim)
    with torch.inference_mode():
        assert torch.equal(learner.act_mean(obs)[0], copy.act_mean(obs)[0])


@pytest.mark.slow  # torch.compile's first build: 40 s here
def test_compiled_learner_gives_the_eager_losses():
    need(shutil.which("g++") is not None, "torch.compile's CPU backend needs a C++ compiler")
    """--compile on (inductor) computes the eager loss terms and gradient (naive: the smallest graph to compile)."""
    import torch

    from cmr_deploy.learn.config import TrainConfig
    from cmr_deploy.learn.distill import learner_compiled, learner_terms

    assert not learner_compiled("on", "lcp") and not learner_compiled("off", "cmr") and learner_compiled("on", "cmr")
    assert learner_compiled("auto", "cmr") and not learner_compiled("auto", "lcp")
    torch.manual_seed(0)
    model, student = _student("naive")
    cfg = TrainConfig(method="naive")
    g = torch.Generator().manual_seed(1)
    b = {"s": torch.randn(64, student.obs_dim, generator=g), "a": 0.3 * torch.randn(64, 29, generator=g)}
    out = []
    for compiled in (False, True):
        model.zero_grad()
        terms = learner_terms(model, cfg, False, compiled)(b)
        sum(terms.values()).backward()
        out.append(
            (
                float(terms["imitation"].detach()),
                torch.cat([p.grad.flatten() for p in model.parameters() if p.grad is not None]),
            )
        )
    assert out[1][0] == pytest.approx(out[0][0], rel=1e-5)
    assert torch.allclose(out[1][1], out[0][1], rtol=1e-4, atol=1e-7)


def test_compile_on_without_a_compiler_is_a_one_line_error(monkeypatch):
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.learn import distill

    monkeypatch.setattr(distill.shutil, "which", lambda name: None)
    assert not distill.learner_compiled("auto", "cmr")  # auto: eager where no compiler is found
    with pytest.raises(CmrError, match="--compile on needs a C\\+\\+ compiler"):
        distill.learner_compiled("on", "cmr")


def test_precision_auto_follows_the_cpu(monkeypatch):
    import torch

    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.learn.distill import learner_bf16

    assert learner_bf16("bf16") and not learner_bf16("fp32")
    for native in (True, False):
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda n=native: n)
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda n=native: n)
        assert learner_bf16("auto") is native
    with pytest.raises(CmrError, match="--precision must be auto, bf16 or fp32, found 'fp16'"):
        learner_bf16("fp16")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--terrain", "lava"], "--terrain: unknown terrain 'lava'"),
        (["--max-difficulty", "1.5"], "--max-difficulty must be in [0, 1], found 1.5"),
        (["--alpha-proprio", "-1"], "--alpha-proprio must be in [0, 10], found -1"),
        (["--lr", "0"], "--lr must be in (0, 1], found 0"),
        (["--lr", "nan"], "--lr must be finite, found nan"),
        (["--history", "0"], "--history must be >= 1 and <= 100, found 0"),
        (["--memory", "-1"], "--memory must be >= 0 and <= 1024, found -1"),
        (["--renew-terrain", "-5"], "--renew-terrain must be >= 0"),
        (["--min-difficulty", "0.8", "--max-difficulty", "0.7"], "--min-difficulty must be in [0, 0.7], found 0.8"),
        (["--hard-weight", "-1"], "--hard-weight must be in [0, 1000], found -1"),
        (["--hard-weight", "inf"], "--hard-weight must be finite, found inf"),
        (["--action-noise", "-0.1"], "--action-noise must be in [0, 10], found -0.1"),
        (["--takeover", "nan"], "--takeover must be finite, found nan"),
        (["--takeover-steps", "0"], "--takeover-steps must be >= 1"),
        (["--perturb", "wind=3"], "--perturb wind=3: expected NAME=VALUE with NAME one of"),
        (["--perturb", "push_mps=1"], "--perturb push_interval_s must be > 0 with push_mps, found 0"),
        (["--envs", "0"], "--envs must be >= 1"),
        (["--learner-envs", "65"], "--learner-envs must be in [0, 64] (--envs), found 65"),
        (["--learner-envs", "64"], "--envs - --learner-envs must be >= --workers, found 0 < 1"),
        (["--workers", "4", "--envs", "8", "--learner-envs", "6"], "found 2 < 4"),
        (["--compile", "maybe"], "Invalid value for '--compile'"),
        (["--init", "missing.pt"], "--init: file not found: missing.pt"),
        (["--workers", "0"], "--workers 0 needs --learner-envs = --envs (64), found 32"),
        (["--algo", "ppo", "--workers", "0"], "--workers must be >= 1 and <= 256, found 0"),
        (["--algo", "ppo", "--memory", "4"], "--memory: an option of --algo dagger, not of --algo ppo"),
        (["--algo", "ppo", "--terrain", "flat"], "--terrain: an option of --algo dagger, not of --algo ppo"),
    ],
)
def test_bad_training_options_are_one_line_errors(args, message, tmp_path, monkeypatch):
    from click.testing import CliRunner

    from cmr_deploy.cli.train import main as train

    monkeypatch.chdir(tmp_path)
    (tmp_path / "teacher.onnx").write_bytes(b"")  # only its existence is checked before these errors
    r = CliRunner().invoke(train, ["--iterations", "1", "--out", "x.pt", "--teacher", "teacher.onnx", *args])
    assert r.exit_code == 2, r.output
    assert message in r.output and "Traceback" not in r.output
    assert not (tmp_path / "x.pt").exists()


@pytest.mark.process
def test_ppo_smoke_starts_from_the_teacher_exactly(tmp_path, teacher_onnx):
    """cmr-train --algo ppo --smoke: critic-only iterations through the real env and rewards; the export
    of its checkpoint acts as the blind teacher on any observation (the height-map branch adds zeros)."""
    import numpy as np
    import onnxruntime as ort

    from cmr_deploy.learn.export import TOLERANCE, export_checkpoint, parity_error

    out = tmp_path / "perceptive.pt"
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.train import main; main()", "--algo", "ppo", "--smoke",
           "--out", str(out), "--teacher", str(teacher_onnx)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "[ppo] it 2/2" in r.stderr and " value " in r.stderr and "reward" in r.stderr
    rep = export_checkpoint(out, tmp_path / "perceptive.onnx")
    assert rep.kind == "cmr-deploy perceptive teacher"
    obs = np.random.default_rng(0).normal(size=(64, 325)).astype(np.float32)
    got = ort.InferenceSession(str(rep.path)).run(None, {"obs": obs})[0]
    want = np.concatenate(
        [ort.InferenceSession(str(teacher_onnx)).run(None, {"actor_obs": o[None, :100]})[0] for o in obs]
    )
    assert parity_error(want, got) <= TOLERANCE


def test_ppo_update_moves_only_the_map_branch_and_reports_the_anchor(teacher_onnx):
    """One actor update on a synthetic rollout: the teacher's layers stay exactly as read (frozen by
    default), the height-map branch and the std move, the critic learns, and the anchor to the
    teacher is in the terms (0 before the update: the actor starts as the teacher)."""
    import numpy as np
    import torch

    from cmr_deploy.learn.config import FinetuneConfig
    from cmr_deploy.learn.finetune import build_policy, make_optimizer, update
    from cmr_deploy.learn.nn.perceptive import PRIVILEGED, mlp_from_onnx

    cfg = FinetuneConfig(teacher=str(teacher_onnx), epochs=2, minibatches=2)
    policy, contract = build_policy(cfg)
    teacher = mlp_from_onnx(cfg.teacher).eval().requires_grad_(False)
    before = {k: v.clone() for k, v in policy.state_dict().items()}
    opt = make_optimizer(policy, cfg)
    T, E, D = 6, 8, contract.obs_dim
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(T, E, D)).astype(np.float32)
    with torch.no_grad():
        mu = policy(torch.from_numpy(obs)).numpy()
    act = (mu + 0.1 * rng.normal(size=mu.shape)).astype(np.float32)
    dist = policy.distribution(torch.from_numpy(obs))
    batch = {
        "obs": obs,
        "priv": rng.normal(size=(T + 1, E, D + PRIVILEGED)).astype(np.float32),
        "act": act,
        "mu": mu,
        "logp": dist.log_prob(torch.from_numpy(act)).sum(-1).detach().numpy(),
        "rew": rng.normal(size=(T, E)).astype(np.float32),
        "done": np.zeros((T, E), bool),
    }
    _, terms = update(policy, opt, batch, cfg, cfg.lr, actor=True, teacher=teacher)
    after = policy.state_dict()
    for k in before:
        moved = not torch.equal(before[k], after[k])
        assert moved == (k.startswith(("actor.branch", "critic", "log_std"))), k
    assert 0.0 < terms["anchor"] < 1.0 and "surrogate" in terms


def test_the_options_are_the_configurations():
    """cmr-train's options are made from the configurations' fields: each option field is an option whose
    help names the field's default (and PPO's where it differs), and a configuration built in code
    refuses a value out of range with the line cmr-train prints for it."""
    import dataclasses

    from cmr_deploy.cli.train import main as train
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.core.options import flag, options
    from cmr_deploy.learn.config import FinetuneConfig, TrainConfig

    params = {p.name: p for p in train.params}
    for f, o in options(TrainConfig):
        assert params[f.name].default is None and flag(f, o) in params[f.name].opts
        assert f"[default: {f.default}" in params[f.name].help
    assert "[default: 1; --algo ppo: 2]" in params["workers"].help
    assert {flag(f, o) for f, o in options(FinetuneConfig)} <= {flag(f, o) for f, o in options(TrainConfig)}
    for cfg, message in [
        (TrainConfig(lr=0.0), "--lr must be in (0, 1], found 0"),
        (TrainConfig(method="sac"), "--method must be one of cmr, him, lcp, naive, found 'sac'"),
        (TrainConfig(min_difficulty=0.8, max_difficulty=0.7), "--min-difficulty must be in [0, 0.7], found 0.8"),
        (TrainConfig(train_alpha_proprio_max=-1.0), "--alpha-proprio must be in [0, 10], found -1"),
        (TrainConfig(perturb={"wind": 3.0}), "--perturb wind=3.0: expected NAME=VALUE"),
        (dataclasses.replace(FinetuneConfig(), envs=1, workers=2), "--envs must be >= --workers, found 1 < 2"),
    ]:
        with pytest.raises(CmrError, match=re.escape(message)):
            cfg.check()
    TrainConfig().check()
    FinetuneConfig().check()


@pytest.mark.parametrize(
    "args, named",
    [
        (["--lr", "0.01"], "--lr"),
        (["--iterations", "50"], "--iterations"),
        (["--terrain", "stairs_up"], "--terrain"),
        (["--noise-terms", "dof_pos"], "--noise-terms"),
        (["--perturb", "kp_scale=0.9"], "--perturb"),
        (["--algo", "ppo", "--iterations", "5"], "--iterations"),
    ],
)
def test_smoke_refuses_the_options_it_would_ignore(args, named, tmp_path, monkeypatch):
    """Issue #61: --smoke runs a short configuration of its own; a training option given with it was silently
    ignored. Now one line (exit 2) naming the option, before anything is written."""
    from click.testing import CliRunner

    from cmr_deploy.cli.train import main as train

    monkeypatch.chdir(tmp_path)
    (tmp_path / "teacher.onnx").write_bytes(b"")
    r = CliRunner().invoke(train, ["--smoke", "--out", "x.pt", "--teacher", "teacher.onnx", *args])
    assert r.exit_code == 2, r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {named}: not taken with --smoke"), r.output
    assert "Traceback" not in r.output and not (tmp_path / "x.pt").exists()
