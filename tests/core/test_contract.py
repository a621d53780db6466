"""Policy contract: parsing, validation against ONNX shapes, one-line errors."""

from __future__ import annotations

import json

import pytest

from cmr_deploy.core import contract as C
from cmr_deploy.core.errors import CmrError


def test_teacher_contract_sizes(teacher_contract):
    c = teacher_contract
    assert c.obs_dim == 100 and len(c.action_joints) == 29
    assert c.control_dt == pytest.approx(0.02)
    assert [t.name for t in c.terms][:2] == ["last_action", "base_ang_vel"]


def test_json_round_trip(teacher_contract):
    again = C.from_json(teacher_contract.to_json())
    assert again == teacher_contract


def test_io_mismatch_names_term_and_sizes(teacher_contract):
    with pytest.raises(CmrError, match=r"sum to 100 .*dof_pos 29.* has 99"):
        teacher_contract.validate_io({"actor_obs": [1, 99]}, {"action": [1, 29]})
    with pytest.raises(CmrError, match=r"29 joints, but model output 'action' has 12"):
        teacher_contract.validate_io({"actor_obs": [1, 100]}, {"action": [1, 12]})
    with pytest.raises(CmrError, match=r"input 'actor_obs' not in model inputs"):
        teacher_contract.validate_io({"obs": [1, 100]}, {"action": [1, 29]})
    teacher_contract.validate_io({"actor_obs": ["batch", 100]}, {"action": ["batch", 29]})


def _raw(c):
    return json.loads(c.to_json())


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda r: r.pop("kp"), "missing key 'kp'"),
        (lambda r: r.__setitem__("kd", r["kd"][:3]), "kd has 3 values, expected 29"),
        (lambda r: r["terms"].append({"name": "bogus"}), "unknown observation term 'bogus'"),
        (lambda r: r.__setitem__("version", 7), "version 7 is not supported"),
        (lambda r: r.__setitem__("action_joints", ["nope_joint"]), "action_joints names 'nope_joint'"),
        (lambda r: r.__setitem__("phase", None), "needs an \\[observation.phase\\]"),
        (lambda r: r.__setitem__("colour", 1), "unknown key 'colour'"),
    ],
)
def test_bad_contracts(teacher_contract, edit, message):
    raw = _raw(teacher_contract)
    edit(raw)
    with pytest.raises(CmrError, match=message):
        C.from_dict(raw)


def test_toml_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("joint_names = [")
    with pytest.raises(CmrError, match="not valid TOML"):
        C.load_toml(bad)
    with pytest.raises(CmrError, match="contract file not found"):
        C.load_toml(tmp_path / "missing.toml")


def test_history_and_height_map_dims(teacher_contract):
    raw = _raw(teacher_contract)
    raw["terms"] = [{"name": "command"}, {"name": "height_map"}, {"name": "history"}]
    raw["height_map"] = {"rows": 15, "cols": 15, "spacing": 0.1}
    raw["history"] = {"length": 6, "terms": [{"name": "base_ang_vel"}, {"name": "dof_pos"}]}
    c = C.from_dict(raw)
    assert c.obs_dim == 3 + 225 + 6 * (3 + 29)
