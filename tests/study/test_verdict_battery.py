"""cmr-verdict at its real size (slow): the quick battery on a shipped export within its budget, a copy
made worse on purpose (its gains 15 % low) judged against it, an identical copy judged the same; the
battery on a user's policy with the Isaac Lab example contract; the edge search against a dense grid."""

from __future__ import annotations

import json
import shutil

import pytest
from support import ROOT
from support.helpers import run_verdict
from support.onnx_models import linear_policy

pytestmark = [pytest.mark.slow, pytest.mark.process]  # each runs cmr-verdict as a process

SHIPPED = ROOT / "export" / "cmr_g1_29dof.onnx"


def scaled_gains(src, dst, factor: float):
    """A copy of an export whose contract's kp are `factor` x its own: the policy meets softer servos than
    it was trained with (the degradation a wrong gain table in a deploy config makes)."""
    import onnx

    m = onnx.load(str(src))
    for p in m.metadata_props:
        if p.key == "cmr_contract":
            c = json.loads(p.value)
            c["kp"] = [k * factor for k in c["kp"]]
            p.value = json.dumps(c)
    onnx.save(m, str(dst))
    return dst


def test_the_quick_battery_judges_a_shipped_export_and_flags_a_degraded_copy(tmp_path):
    """The quick battery on cmr_g1_29dof within its 2-minute budget (wall clock, 20 % slack for the last
    round's estimate); its action-latency margin reaches 20 ms (its envelope's is 40 ms). A copy with
    its gains 15 % low has a narrower margin, fails a check the original passes, and --baseline says so
    with exit 1; an identical copy: exit 0, no finding."""
    good = tmp_path / "good"
    r = run_verdict("--policy", SHIPPED, "-o", good, "--quick")
    assert r.returncode == 0, r.stderr
    v = json.loads((good / "verdict.json").read_text())
    assert not v["budget_spent"] and v["wall_s"] <= 1.2 * 120, v["wall_s"]
    assert v["summary"]["checks"] == 21  # 19, and standing and stopping (issue #53)
    lat = next(c for c in v["checks"] if c["name"] == "action_latency_ms (high)")
    assert lat["verdict"] == "pass" and lat["margin"]["passes_to"] >= 20

    bad = scaled_gains(SHIPPED, tmp_path / "soft.onnx", 0.85)
    r = run_verdict("--policy", bad, "-o", tmp_path / "bad", "--quick", "--baseline", good / "verdict.json")
    assert r.returncode == 1, r.stderr
    w = json.loads((tmp_path / "bad" / "verdict.json").read_text())
    wl = next(c for c in w["checks"] if c["name"] == "action_latency_ms (high)")
    assert wl["margin"]["passes_to"] is None or wl["margin"]["passes_to"] < lat["margin"]["passes_to"]
    flipped = [f for f in w["baseline"]["findings"] if f["what"] == "verdict" and f["change"] == "worse"]
    assert flipped, w["baseline"]["findings"]
    assert any(f["what"] == "margin" and f["check"] == "action_latency_ms (high)" for f in w["baseline"]["findings"])

    same = shutil.copy(SHIPPED, tmp_path / "same.onnx")
    r = run_verdict("--policy", same, "-o", tmp_path / "same", "--quick", "--baseline", good / "verdict.json")
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "same" / "verdict.json").read_text())
    assert s["baseline"]["findings"] == [] and s["summary"] == v["summary"]


def test_the_battery_runs_on_a_users_policy_with_the_isaac_lab_example_contract(tmp_path):
    """A policy with no cmr_contract metadata, given the Isaac Lab example contract: the battery runs,
    its report says what the contract says; a policy that knows nothing falls, and fails."""
    from cmr_deploy.core import contract as C

    toml = ROOT / "examples" / "contracts" / "isaaclab_g1_29dof_history.toml"
    c = C.load_toml(toml)
    pol = linear_policy(tmp_path / "policy.onnx", None, obs_dim=c.obs_dim, act_dim=len(c.action_joints))
    out = tmp_path / "v"
    r = run_verdict("--policy", pol, "--contract", toml, "-o", out, "--quick", "--axes", "action_latency_ms")
    assert r.returncode == 0, r.stderr
    v = json.loads((out / "verdict.json").read_text())
    assert v["policy"]["contract"].endswith("isaaclab_g1_29dof_history.toml")
    assert v["contract"]["history"] == c.history.length and v["contract"]["joints driven"] == len(c.joint_names)
    assert v["summary"]["pass"] == 0 and v["summary"]["fail"] >= 1
    assert (out / "worst.rrd").is_file() and (out / "verdict.html").is_file()


SEARCH_AGAINST_GRID = """
import json, sys
from cmr_deploy.policy.commands import ranges_for
from cmr_deploy.policy.onnx import OnnxPolicy
from cmr_deploy.study.verdict.battery import Plan, battery
from cmr_deploy.study.verdict.run import Runner, grid_edge, run_battery
if __name__ == "__main__":
    path = sys.argv[1]
    check = next(c for c in battery() if c.name == "action_latency_ms (high)")
    commands = ranges_for({}, [OnnxPolicy(path).contract])
    dense = grid_edge(Runner(path, None, None, commands, Plan()), check, 32)
    found = run_battery(Runner(path, None, None, commands, Plan()), [check])["checks"][0]
    m = found["margin"]
    searched = check.levels.index(m["fails_from"]) if m["fails_from"] is not None else len(check.levels)
    print(json.dumps({"dense": dense, "searched": searched, "episodes": found["episodes"], "grid": len(check.levels)}))
"""


def test_the_search_finds_the_dense_grids_edge_in_fewer_episodes(tmp_path):
    """action_latency_ms on cmr_g1_29dof, the battery's grid (10 to 100 ms by 10): every level with 32
    episodes judged by the envelope's fixed rule, against the search: the same edge within one grid
    step, in fewer episodes (in a process of its own: its worker pool ends with it)."""
    import subprocess
    import sys

    script = tmp_path / "search_against_grid.py"
    script.write_text(SEARCH_AGAINST_GRID)
    r = subprocess.run([sys.executable, str(script), str(SHIPPED)], capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.strip().splitlines()[-1])
    assert abs(got["dense"] - got["searched"]) <= 1, got
    assert got["episodes"] < 32 * got["grid"], got


def test_the_full_battery_runs_end_to_end_at_a_smoke_runs_size(tmp_path):
    """Issue #61: cmr-verdict without --quick (the whole battery: every noise case, traverse, axis and start
    check) at a smoke run's size (CMR_SMOKE: 2 episodes of 2 s per level, no measurement): every check of
    battery() is in the report and ran a level, within the budget; the quick battery's list is a part of it."""
    from cmr_deploy.study.verdict.battery import AXES, FORWARD_TERRAINS, NOISES, START_MODES, battery

    out = tmp_path / "v"
    r = run_verdict("--policy", SHIPPED, "-o", out, "--no-recording", env={"CMR_SMOKE": "1"})
    assert r.returncode == 0, r.stderr
    v = json.loads((out / "verdict.json").read_text())
    names = [c["name"] for c in v["checks"]]
    assert names == [c.name for c in battery()] and v["summary"]["checks"] == len(names)
    only_full = set(names) - {c.name for c in battery(quick=True)}
    assert {"forward stairs_down", "forward balance_beam", "tracking slope, noise II", "start: turn",
            "start: steps", "effort_scale (low)", "armature_scale (high)"} <= only_full
    sides = sum(1 for low, high in AXES.values() for levels in (low, high) if levels)
    assert len(names) == 3 * len(NOISES) + len(FORWARD_TERRAINS) + sides + len(START_MODES)
    assert all(c["episodes"] > 0 for c in v["checks"]) and not v["budget_spent"] and v["provenance"]["smoke"]


def test_the_dance_gets_a_decided_clip_verdict_with_margins(tmp_path):
    """holosoma's PPO dance (../shared/motion), the quick clip battery within 4 minutes: every check decided;
    the clip without noise's neighbour, noise I, passes; the action latency's edge is found inside its grid
    (a dance that tolerated any latency, or none, would say the battery measures nothing)."""
    from support import SHARED, need

    dance = SHARED / "motion" / "ppo_g1_29dof_dancing.onnx"
    need(dance.is_file(), "../shared/motion/ppo_g1_29dof_dancing.onnx is absent")
    out = tmp_path / "v"
    r = run_verdict("--policy", dance, "-o", out, "--quick", "--budget-min", 4)
    assert r.returncode == 0, r.stderr
    v = json.loads((out / "verdict.json").read_text())
    checks = {c["name"]: c for c in v["checks"]}
    assert v["summary"]["not decided"] == 0 and checks["clip, noise I"]["verdict"] == "pass"
    m = checks["action_latency_ms (high)"]["margin"]
    assert m["passes_to"] is not None and m["fails_from"] is not None, m
    assert v["motion"]["played_s"] == 10.0
