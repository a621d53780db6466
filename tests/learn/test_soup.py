"""cmr-soup: the mean of fine-tunes of one checkpoint, its lineage in infos, and one-line refusals."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from support import TEACHER_TOML  # noqa: E402
from support.helpers import assert_refused, invoke  # noqa: E402

from cmr_deploy.cli.soup import main as soup_cli  # noqa: E402
from cmr_deploy.core import contract as C  # noqa: E402
from cmr_deploy.learn.nn import checkpoint  # noqa: E402
from cmr_deploy.learn.nn.models import ActorCritic, ArchConfig  # noqa: E402
from cmr_deploy.learn.student_contract import cmr_observation  # noqa: E402

BASE = {"command": "cmr-train --seed 0", "samples": 1000, "wall_s": 10.0}


@pytest.fixture(scope="module")
def contract():
    return cmr_observation(C.load_toml(TEACHER_TOML))


def member(path, contract, seed, stages, method="cmr"):
    torch.manual_seed(seed)
    model = ActorCritic(ArchConfig.from_contract(method, contract))
    checkpoint.save(path, model, contract, it=seed, infos={"recipe": "r", "stages": stages})
    return path


@pytest.fixture()
def two(tmp_path, contract):
    a = member(tmp_path / "a.pt", contract, 1, [BASE, {"command": "cmr-train --seed 1", "samples": 200, "wall_s": 2.0}])
    b = member(tmp_path / "b.pt", contract, 2, [BASE, {"command": "cmr-train --seed 2", "samples": 300, "wall_s": 3.0}])
    return a, b


def test_soup_is_the_mean_and_keeps_the_lineage(two, tmp_path):
    a, b = two
    out = tmp_path / "soup.pt"
    r = invoke(soup_cli, [a, b, "-o", out, "--recipe", "v8"])
    assert r.exit_code == 0, r.output
    got, wa, wb = (torch.load(p, weights_only=True)["model_state_dict"] for p in (out, a, b))
    assert got.keys() == wa.keys()
    for k in got:
        assert torch.allclose(got[k], (wa[k] + wb[k]) / 2), k
    assert not torch.allclose(got["actor.0.weight"], wa["actor.0.weight"])  # the members differ
    infos = torch.load(out, weights_only=True)["infos"]
    assert infos["stages"][0] == BASE and len(infos["stages"]) == 2
    assert infos["recipe"] == "v8" and infos["command"].endswith("--recipe v8")
    soup_stage = infos["stages"][1]
    assert [m["stages"][0]["samples"] for m in soup_stage["members"]] == [200, 300]
    assert soup_stage["samples"] == 500 and infos["samples_total"] == 1500
    assert all(len(m["sha256"]) == 64 for m in soup_stage["members"])
    assert str(tmp_path) not in repr(infos)  # no folder of this machine in the artifact
    model, _, kind = checkpoint.load_any(out)  # it rebuilds as a student
    assert kind == "cmr-deploy cmr"


def test_the_common_checkpoint_may_be_a_member(tmp_path, contract):
    base = member(tmp_path / "base.pt", contract, 0, [BASE])
    a = member(tmp_path / "a.pt", contract, 1, [BASE, {"command": "x", "samples": 200, "wall_s": 2.0}])
    out = tmp_path / "soup.pt"
    assert invoke(soup_cli, [base, a, "-o", out]).exit_code == 0
    infos = torch.load(out, weights_only=True)["infos"]
    assert infos["recipe"] == "r"  # the first member's
    assert infos["samples_total"] == 1200 and [m["stages"] for m in infos["stages"][1]["members"]][0] == []


def test_weights_interpolate_a_checkpoint_and_its_fine_tune(tmp_path, contract):
    """--weight 1 --weight 3: a quarter of the first, three quarters of the second (WiSE-FT's a = 0.75)."""
    base = member(tmp_path / "base.pt", contract, 0, [BASE])
    a = member(tmp_path / "a.pt", contract, 1, [BASE, {"command": "x", "samples": 200, "wall_s": 2.0}])
    out = tmp_path / "soup.pt"
    r = invoke(soup_cli, [base, a, "-o", out, "--weight", "1", "--weight", "3"])
    assert r.exit_code == 0, r.output
    got, w0, w1 = (torch.load(p, weights_only=True)["model_state_dict"] for p in (out, base, a))
    for k in got:
        assert torch.allclose(got[k], 0.25 * w0[k] + 0.75 * w1[k]), k
    infos = torch.load(out, weights_only=True)["infos"]
    assert [m["weight"] for m in infos["stages"][1]["members"]] == [0.25, 0.75]
    assert infos["command"].endswith("--weight 1.0 --weight 3.0")


def test_a_checkpoint_written_before_later_fields_soups_with_its_fine_tune(tmp_path, contract):
    """The shipped students' files predate the arch's memory fields and the contract's action_offset and
    commands; read, they equal their fine-tunes', so the two average."""
    old = member(tmp_path / "old.pt", contract, 0, [BASE])
    obj = torch.load(old, weights_only=True)
    for key in ("memory", "memory_in"):
        obj["cmr"]["arch"].pop(key, None)
    for key in ("action_offset", "commands"):
        obj["cmr"]["contract"].pop(key, None)
    torch.save(obj, old)
    a = member(tmp_path / "a.pt", contract, 1, [BASE, {"command": "x", "samples": 200, "wall_s": 2.0}])
    r = invoke(soup_cli, [old, a, "-o", tmp_path / "soup.pt"])
    assert r.exit_code == 0, r.output


def test_refusals_write_nothing(two, tmp_path, contract):
    a, b = two
    out = tmp_path / "soup.pt"
    other = member(tmp_path / "other.pt", contract, 3, [{"command": "cmr-train --seed 9", "samples": 5, "wall_s": 1.0}])
    him = member(tmp_path / "him.pt", contract, 4, [BASE], method="him")
    copy = tmp_path / "copy.pt"
    copy.write_bytes(a.read_bytes())
    bare = tmp_path / "bare.pt"
    member(bare, contract, 5, [BASE])
    obj = torch.load(bare, weights_only=True)
    obj["infos"] = {}
    torch.save(obj, bare)
    listed = tmp_path / "listed.pt"
    obj["infos"] = ["not", "a", "dict"]
    torch.save(obj, listed)
    renamed = tmp_path / "renamed.pt"
    member(renamed, contract, 7, [BASE])
    obj = torch.load(renamed, weights_only=True)
    obj["cmr"]["contract"]["name"] = "another"
    torch.save(obj, renamed)
    junk = member(tmp_path / "junk.pt", contract, 8, [{**BASE, "samples": "many"}])
    nan = tmp_path / "nan.pt"
    member(nan, contract, 6, [BASE])
    obj = torch.load(nan, weights_only=True)
    obj["model_state_dict"]["actor.0.bias"][0] = float("nan")
    torch.save(obj, nan)
    cases = [
        ([a], "1 checkpoint given, expected 2"),
        ([a, a], "given twice"),
        ([a, copy], "given twice"),
        ([a, other], "share no training stage"),
        ([a, him], "another arch"),
        ([a, renamed], "another contract"),
        ([a, bare], "no 'stages' record"),
        ([a, listed], "no 'stages' record"),
        ([a, nan], "'actor.0.bias' is not finite"),
        ([a, junk], "infos.stages[0] has samples 'many'"),
        ([a, tmp_path / "missing.pt"], "not found"),
    ]
    for args, needle in cases:
        assert_refused(invoke(soup_cli, [*args, "-o", out]), needle)
        assert not out.exists()
    for weights, needle in ((["1"], "1 weights for 2 checkpoints"), (["1", "0"], "expected finite numbers > 0"),
                            (["1", "nan"], "expected finite numbers > 0"), (["-1", "2"], "> 0")):
        assert_refused(invoke(soup_cli, [a, b, "-o", out, *[x for w in weights for x in ("--weight", w)]]), needle)
        assert not out.exists()
    assert_refused(invoke(soup_cli, [a, b, "-o", tmp_path / "soup.onnx"]), "expected a .pt")
    assert_refused(invoke(soup_cli, [a, b, "-o", a]), "is one of the checkpoints")
