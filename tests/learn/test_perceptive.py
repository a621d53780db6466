"""The perceptive teacher's start: the blind teacher read back from its ONNX initializers (parity with
onnxruntime), and a zero-initialized height-map branch that leaves its actions unchanged."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from cmr_deploy.core.errors import CmrError  # noqa: E402
from cmr_deploy.learn.export import TOLERANCE, parity_error  # noqa: E402
from cmr_deploy.learn.nn.perceptive import PerceptiveActor, mlp_from_onnx  # noqa: E402


def ort_actions(path, obs: np.ndarray, name: str) -> np.ndarray:
    import onnxruntime as ort

    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    return np.concatenate([sess.run(None, {name: o[None]})[0] for o in obs])


def test_teacher_weights_from_its_onnx_match_onnxruntime(teacher_onnx):
    net = mlp_from_onnx(teacher_onnx)
    obs = np.random.default_rng(0).normal(0, 1, (200, 100)).astype(np.float32)
    with torch.no_grad():
        mine = net(torch.from_numpy(obs)).numpy()
    assert parity_error(mine, ort_actions(teacher_onnx, obs, "actor_obs")) <= TOLERANCE


def test_zero_branch_keeps_the_teachers_actions_and_can_learn(teacher_onnx):
    net = mlp_from_onnx(teacher_onnx)
    actor = PerceptiveActor(net, map_dim=225)
    obs, hm = torch.randn(64, 100), torch.randn(64, 225)
    with torch.no_grad():
        assert torch.equal(actor(obs, hm), net(obs))
    actor(obs, hm).pow(2).sum().backward()
    out = actor.branch[-1]
    assert out.weight.grad.abs().sum() > 0  # the map branch receives gradient at once
    assert actor.branch[0].weight.grad.abs().sum() == 0  # and its inner layers once the output moves


def test_not_a_gemm_mlp(tmp_path):
    from support.helpers import contract_for_tests
    from support.onnx_models import linear_policy

    p = linear_policy(tmp_path / "matmul.onnx", contract_for_tests())  # MatMul, not Gemm
    with pytest.raises(CmrError, match="node MatMul .* is not part of a Gemm MLP"):
        mlp_from_onnx(p)
