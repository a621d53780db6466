"""Students with memory (`cmr-train --memory H`): a GRU stepped once per policy step, its state zeroed
with each episode. What the learner unrolls over a buffered sequence is what the rollout did, the
export steps it as the runtime feeds it back, and a feed-forward student widened to it acts as before."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from test_recurrent_teacher import lstm_teacher  # noqa: E402,F401  (the fixture)

from cmr_deploy.core import contract as C  # noqa: E402
from cmr_deploy.learn.config import DEFAULT_TEACHER_CONTRACT, TrainConfig  # noqa: E402
from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig, RecurrentStudent  # noqa: E402
from cmr_deploy.learn.storage import ChunkBuffer, Sequences  # noqa: E402
from cmr_deploy.learn.student_contract import cmr_observation  # noqa: E402

STUDENT = cmr_observation(C.load_toml(DEFAULT_TEACHER_CONTRACT), history=6)


def _model(method: str, memory: int, seed: int = 0) -> ActorCritic:
    torch.manual_seed(seed)
    return ActorCritic(ArchConfig.from_contract(method, STUDENT, memory=memory)).eval()


@pytest.mark.parametrize("method", ["cmr", "him", "naive"])
def test_the_memory_steps_on_the_proprioceptive_frame_only(method):
    cfg = _model(method, 8).cfg
    sl = STUDENT.term_slices()
    covered = {i for a, b in cfg.memory_in for i in range(a, b)}
    assert covered == {i for k, (a, b) in sl.items() if k not in ("history", "height_map") for i in range(a, b)}
    assert ArchConfig.from_contract(method, STUDENT).memory_in == []  # no memory, as before


def test_a_sequence_unrolled_equals_the_steps_with_resets():
    """act_sequence (the learner's unroll) = memory_step then act_mean per step, the state zeroed
    before each episode's first step, and = the export's module stepped with its state fed back."""
    model = _model("cmr", 8)
    T, B = 7, 3
    g = torch.Generator().manual_seed(3)
    obs = torch.randn(T, B, STUDENT.obs_dim, generator=g)
    h0 = torch.randn(B, 1, 8, generator=g)
    starts = torch.zeros(T, B, dtype=torch.bool)
    starts[3, 1] = starts[5, 0] = True
    with torch.no_grad():
        seq, _ = model.act_sequence(obs, h0, starts)
        h, steps, exported = h0, [], RecurrentStudent(model)
        he = h0
        for t in range(T):
            h = model.memory_step(obs[t], h * (~starts[t]).float()[:, None, None])
            steps.append(model.act_mean(obs[t], h[:, 0])[0])
            a, he = exported(obs[t], he * (~starts[t]).float()[:, None, None])
            torch.testing.assert_close(a, steps[-1], rtol=0, atol=0)
    torch.testing.assert_close(seq, torch.stack(steps), rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("method", ["cmr", "lcp"])
def test_a_feed_forward_student_widened_to_a_memory_acts_as_before(method, tmp_path):
    from cmr_deploy.learn.distill_runner import _load_init
    from cmr_deploy.learn.nn import checkpoint

    ff = _model(method, 0, seed=1)
    checkpoint.save(tmp_path / "ff.pt", ff, STUDENT, None, 1, {})
    mem = _model(method, 8, seed=2)
    _load_init(mem, str(tmp_path / "ff.pt"), STUDENT)
    obs = torch.randn(5, STUDENT.obs_dim)
    with torch.no_grad():
        out = ff(obs)
        want = out[0] if isinstance(out, tuple) else out
        got, _ = RecurrentStudent(mem)(obs, torch.randn(5, 1, 8))  # whatever the state holds
    torch.testing.assert_close(got, want, rtol=0, atol=1e-6)
    assert not torch.equal(mem.memory.weight_ih_l0, torch.zeros_like(mem.memory.weight_ih_l0))  # GRU initialised


def test_sequences_are_two_consecutive_chunks_of_one_environment():
    T, E, D, A, H = 3, 4, 2, 1, 2
    buf = ChunkBuffer(3, T, E, D, A, H)
    for c in range(5):  # a ring of 3: chunks 2, 3, 4 remain, 4 the newest (no successor)
        val = c * 100 + np.arange(T)[:, None] * 10 + np.arange(E)[None, :]  # chunk, step, environment
        buf.add({"s_a": np.repeat(val[..., None], D, -1), "s_b": np.zeros((T, E, D)), "a_t": val[..., None],
                 "v": np.zeros((T, E, 3)), "done": np.zeros((T, E), bool),
                 "h0": np.repeat((c * 100 + np.arange(E))[:, None, None], H, -1)})
    seqs = Sequences([64], T, D, A, H)
    b = {k: v.numpy() for k, v in seqs.fill([buf], np.random.default_rng(0)).items()}
    first, env = b["a"][0, :, 0] // 100, b["a"][0, :, 0] % 10
    assert set(first.astype(int)) == {2, 3}
    steps = np.arange(2 * T)
    want = np.where(steps[:, None] < T, first, first + 1) * 100 + (steps % T)[:, None] * 10 + env
    np.testing.assert_array_equal(b["a"][..., 0], want)
    np.testing.assert_array_equal(b["s"][..., 0], want)
    np.testing.assert_array_equal(b["h0"][:, 0, 0], first * 100 + env)


def test_the_learner_unrolls_what_the_rollout_did(lstm_teacher):  # noqa: F811
    """Over two consecutive chunks of a rollout (episodes restarting inside), the learner's unroll from
    the first chunk's stored state ends in the state the collector carried into the third chunk."""
    from cmr_deploy.learn.distill_rollout import Collector

    cfg = dataclasses.replace(TrainConfig(), teacher=str(lstm_teacher), teacher_contract="", steps=20,
                              episode_s=0.5, envs=2, learner_envs=2, workers=0, terrains=["flat"],
                              memory=8)
    collector = Collector(cfg, [(0, 2)])
    torch.manual_seed(0)
    one, two, three = (collector.rollout(beta=0.0) for _ in range(3))
    assert one["done"].any() or two["done"].any()  # 25-step episodes: at least one restart inside
    obs = torch.from_numpy(np.concatenate([one["s_a"], two["s_a"]]))
    done = np.concatenate([one["done"], two["done"]])
    model = collector.model
    h = torch.from_numpy(one["h0"])
    with torch.no_grad():
        for t in range(obs.shape[0]):
            h = model.memory_step(obs[t], h)
            h = h * torch.from_numpy(~done[t]).float()[:, None, None]  # the episode ended: zero for the next
    np.testing.assert_allclose(h.numpy(), three["h0"], rtol=0, atol=1e-6)
    assert np.abs(three["h0"]).sum() > 0
