"""cmr-verdict: the sequential rule, the edge search and the comparison on their own; the command end to end
at a smoke run's size; every bad input refused in one line with nothing written. The battery at its real
size is in test_verdict_battery.py (slow)."""

from __future__ import annotations

import json

import pytest
from support import ROOT
from support.helpers import assert_refused, invoke, run_verdict

from cmr_deploy.study.verdict import compare, rule
from cmr_deploy.study.verdict.battery import AXES, REQUIRED, Plan, battery
from cmr_deploy.study.verdict.search import Search

SHIPPED = ROOT / "export" / "cmr_g1_29dof.onnx"
SMOKE = {"CMR_SMOKE": "1"}  # 2 episodes of 2 s per level: the command end to end, measuring nothing


def test_the_falls_test_decides_as_wald_bounds_say():
    """alpha 0.1: 22 fall-free episodes pass, 21 do not yet; 3 falls in the first 16 fail; 2 falls in 48
    stay undecided (the cap's 'not decided')."""
    assert rule.clean_episodes_to_pass(0.1) == 22
    assert rule.falls_decision(0, 22, 0.1) == rule.PASS and rule.falls_decision(0, 21, 0.1) == rule.OPEN
    assert rule.falls_decision(3, 16, 0.1) == rule.FAIL
    assert rule.falls_decision(2, 48, 0.1) == rule.OPEN
    assert rule.falls_decision(0, 14, 0.2) == rule.PASS and rule.falls_decision(0, 13, 0.2) == rule.OPEN


def test_tracking_is_decided_at_two_standard_errors_of_its_reference():
    ref = rule.Level(0, tuple([0.30, 0.32, 0.31, 0.29] * 8))
    assert rule.tracking_decision(rule.Level(0, tuple([0.33, 0.35, 0.34, 0.32] * 8)), ref) == rule.PASS
    assert rule.tracking_decision(rule.Level(0, tuple([0.50, 0.52, 0.51, 0.49] * 8)), ref) == rule.FAIL
    noisy = rule.Level(0, (0.1, 0.9, 0.2, 0.8))  # mean 0.5 against 1.25 x 0.305: the interval straddles
    assert rule.tracking_decision(noisy, ref) == rule.OPEN
    assert rule.decide(rule.Level(5, tuple([0.31] * 16)), ref, 0.1) == rule.FAIL  # falls fail it alone


@pytest.mark.parametrize("edge", [0, 3, 7, 10])
def test_the_search_finds_a_monotone_edge_in_few_probes(edge):
    """On a grid of 10 levels whose first failing level is `edge` (10: none fails), bisection from the
    required level ends with passes_to = edge - 1 and fails_from = edge, probing at most 5 levels."""
    s = Search(10, required=2)
    probes = 0
    while (k := s.next()) is not None:
        s.tell(k, rule.PASS if k < edge else rule.FAIL)
        probes += 1
    assert s.margin() == (edge - 1, edge) and probes <= 5
    assert s.verdict == (rule.PASS if 2 < edge else rule.FAIL)


def test_a_level_left_undecided_never_counts_as_passing():
    s = Search(6, required=1)
    s.tell(1, rule.PASS)
    s.tell(s.next(), rule.OPEN)  # level 3
    assert s.margin()[1] == 3 and s.next() == 2


def test_the_battery_names_every_axis_it_requires_and_quick_is_a_subset():
    full, quick = battery(), battery(quick=True)
    names = {c.name for c in full}
    assert {c.name for c in quick} < names
    for axis, sides in AXES.items():
        for levels, req in zip(sides, REQUIRED[axis]):
            assert (req is None) == (not levels) and (req is None or req in levels), axis
    assert len(battery(second_robot=True)) == len(full) + 1
    assert Plan.quick().cap < Plan().cap


def test_a_run_s_first_seconds_are_checks_and_a_drifting_stand_fails_its_episode():
    """Standing, stopping, turning and command steps are checks in every battery; a standing episode fails by
    falling or by drifting more than STAND_DRIFT m/s (net displacement / length), the others by falling."""
    from cmr_deploy.study.verdict.battery import QUICK_START, STAND_DRIFT, START_MODES
    from cmr_deploy.study.verdict.run import failed, level_of

    for b, modes in ((battery(), START_MODES), (battery(quick=True), QUICK_START)):
        start = [c for c in b if c.kind == "start"]
        assert [c.settings[0].mode for c in start] == list(modes)
        assert all(c.settings[0].duration >= 20 and c.settings[0].terrain == "flat" for c in start)
    still = {"fall_rate": 0.0, "success": 0.0, "distance": 0.5, "episode_length": 20.0}  # 0.025 m/s
    drifting = dict(still, distance=20.0 * (STAND_DRIFT + 0.01))
    fallen = dict(still, fall_rate=1.0)
    assert not failed(still, "start", "stand")
    assert failed(drifting, "start", "stand") and failed(fallen, "start", "stand")
    assert not failed(drifting, "start", "stop") and failed(fallen, "start", "turn")
    rows = [dict(r, tracking_error_lin=0.1) for r in (still, drifting, fallen)]
    assert level_of(rows, "start", "stand").falls == 2 and level_of(rows, "start", "steps").falls == 1


def _verdict(levels: dict[float, tuple[int, list[float]]], passes_to, fails_from) -> dict:
    rows = [{"level": v, "decision": "pass", "episodes": len(t), "falls": k, "failures": k,
             "tracking_error_lin": sum(t) / len(t),
             "episode_rows": [{"episode": i, "tracking_error_lin": x} for i, x in enumerate(t)]}
            for v, (k, t) in levels.items()]
    grid = [10, 20, 30, 40, 50]
    return {"checks": [{"name": "action_latency_ms (high)", "verdict": "pass", "levels": rows, "grid": grid,
                        "margin": {"passes_to": passes_to, "fails_from": fails_from, "open_levels": []}}]}


def test_compare_flags_a_narrower_margin_and_worse_levels_and_nothing_on_an_identical_copy():
    good = _verdict({20: (0, [0.30, 0.31, 0.32, 0.33] * 4)}, 40, 50)
    assert compare.compare(good, json.loads(json.dumps(good))) == []
    bad = _verdict({20: (6, [0.40, 0.41, 0.42, 0.43] * 4)}, 10, 20)
    found = {(f["what"], f["change"]) for f in compare.compare(bad, good)}
    assert {("margin", "worse"), ("falls at 20", "worse"), ("tracking_error_lin at 20", "worse")} <= found
    assert {f["change"] for f in compare.compare(good, bad)} == {"better"}


def _main():
    from cmr_deploy.cli.verdict import main

    return main


@pytest.mark.process
def test_a_smoke_run_writes_the_whole_report(tmp_path):
    """At a smoke run's size (2 episodes of 2 s per level): verdict.json, verdict.html (the verdict
    first), margins.png, worst.rrd of the failed checks. --baseline end to end: test_verdict_battery.py."""
    out = tmp_path / "v"
    r = run_verdict("--policy", SHIPPED, "-o", out, "--quick", "--axes", "action_latency_ms,kp_scale", env=SMOKE)
    assert r.returncode == 0, r.stderr
    v = json.loads((out / "verdict.json").read_text())
    assert v["schema"] == "cmr-verdict/1" and v["provenance"]["smoke"] and v["provenance"]["versions"]["mujoco"]
    assert v["summary"]["checks"] == len(v["checks"]) == sum(v["summary"][k] for k in ("pass", "fail", "not decided"))
    assert {"action_latency_ms (high)", "kp_scale (low)", "kp_scale (high)"} <= {c["name"] for c in v["checks"]}
    start = {c["name"]: c for c in v["checks"] if c["kind"] == "start"}
    assert set(start) == {"start: stand", "start: stop"}  # --quick's
    assert start["start: stand"]["levels"][0]["drift"] is not None
    page = (out / "verdict.html").read_text()
    assert "start: stand" in page and "drift" in page
    assert page.index("pass,") < page.index("<table") and (out / "margins.png").stat().st_size > 1000
    if v["summary"]["fail"]:
        assert (out / "worst.rrd").stat().st_size > 0 and len(v["recordings"]) == v["summary"]["fail"]
    assert str(tmp_path) not in (out / "verdict.json").read_text()  # no path of this machine


def test_bad_input_is_one_line_and_writes_nothing(tmp_path):
    not_onnx = tmp_path / "p.onnx"
    not_onnx.write_text("hello")
    bad_json = tmp_path / "b.json"
    bad_json.write_text("{")
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"schema": "something else"}))
    ident = tmp_path / "identified.json"
    ident.write_text(json.dumps({"axes": {"kp_scale": {"value": 1.0}}}))
    exists = tmp_path / "exists"
    exists.mkdir()
    out = tmp_path / "out"
    cases = [
        (["--policy", tmp_path / "missing.onnx", "-o", out], "--policy"),
        (["--policy", not_onnx, "-o", out], "p.onnx"),
        (["--policy", SHIPPED, "-o", exists], "-o"),
        (["--policy", SHIPPED, "-o", out, "--budget-min", "0"], "--budget-min"),
        (["--policy", SHIPPED, "-o", out, "--axes", "warp_drive"], "warp_drive"),
        (["--policy", SHIPPED, "-o", out, "--axes", ","], "--axes"),
        (["--policy", SHIPPED, "-o", out, "--workers", "0"], "--workers"),
        (["--policy", SHIPPED, "-o", out, "--baseline", bad_json], "--baseline"),
        (["--policy", SHIPPED, "-o", out, "--baseline", other], "schema"),
        (["--policy", SHIPPED, "-o", out, "--identified", ident], "--identified"),
        (["--policy", SHIPPED, "-o", out, "--second-robot", not_onnx], "--second-robot"),
        (["--policy", SHIPPED, "-o", out, "--baseline-contract", not_onnx], "--baseline-contract"),
        (["--policy", SHIPPED], "-o"),
    ]
    for args, needle in cases:
        r = invoke(_main(), args)
        assert_refused(r, needle)
        assert not out.exists() and not list(tmp_path.glob(".out*")), args


def test_the_identified_gap_is_placed_on_each_searched_margin():
    """identified.json's values on the battery's margins (study.gap.place): a latency interval inside the
    margin, a kp interval reaching past the low side's, an axis the battery did not search left out."""
    from cmr_deploy.study.verdict.verdict import placements

    def axis(name, side, passes_to):
        return {"kind": "axis", "axis": name, "side": side, "margin": {"passes_to": passes_to}}

    checks = [axis("action_latency_ms", "high", 40), axis("kp_scale", "low", 0.9), axis("kp_scale", "high", None)]
    identified = {"action_latency_ms": {"value": 15.0, "low": 12.0, "high": 18.0},
                  "kp_scale": {"value": 0.88, "low": 0.85, "high": 0.91},
                  "armature_scale": {"value": 1.1, "low": 1.0, "high": 1.2}}
    rows = {r["axis"]: r for r in placements(identified, checks)}
    assert set(rows) == {"action_latency_ms", "kp_scale"}
    assert rows["action_latency_ms"]["verdict"] == "inside"
    assert rows["kp_scale"]["verdict"] == "edge" and rows["kp_scale"]["margin"] == "0.9 / 1"


@pytest.mark.process
def test_the_second_robot_model_is_a_check_of_its_own(tmp_path, reference_g1):
    """--second-robot: the unperturbed run on that model, against the project's; its file in provenance."""
    out = tmp_path / "v"
    r = run_verdict("--policy", SHIPPED, "-o", out, "--quick", "--axes", "action_latency_ms",
                         "--second-robot", reference_g1, "--no-recording", env=SMOKE)
    assert r.returncode == 0, r.stderr
    v = json.loads((out / "verdict.json").read_text())
    model = next(c for c in v["checks"] if c["name"] == "second robot model")
    assert model["levels"][0]["episodes"] == 2 and model["reference"].startswith("flat d0.5, noise I")
    assert v["provenance"]["second_robot"]["sha256"] and not (out / "worst.rrd").exists()


@pytest.mark.parametrize(
    "grid, passes_to, fails_from, open_levels, words",
    [  # issue #61: forward stairs_up of the shipped CMR's quick verdict read "passes to nominal, fails from 0"
        ((0.0, 0.2, 0.5), None, 0.0, [], "fails at every level tried, from 0"),
        ((0.0, 0.2, 0.5), None, 0.0, [0.5], "fails from 0, the grid's first level (not decided at 0.5)"),
        ((10, 20, 30), 20, 30, [], "passes to 20, fails from 30"),
        ((10, 20, 30), 30, None, [], "passes at every level of the grid, to 30"),
        ((10, 20, 30), 10, None, [20], "passes to 10, not decided past it (not decided at 20)"),
        ((10, 20, 30), None, 20, [10], "no level shown to pass, fails from 20 (not decided at 10)"),
        ((10, 20, 30), None, None, [10], "no level decided (not decided at 10)"),
    ],
)
def test_a_margin_says_what_its_grid_shows(grid, passes_to, fails_from, open_levels, words):
    """The margin's words from a constructed grid: never "passes to nominal" where no level passed."""
    from cmr_deploy.study.verdict.compare import margin_words

    c = {"grid": list(grid), "margin": {"passes_to": passes_to, "fails_from": fails_from, "open_levels": open_levels}}
    assert margin_words(c) == words
    assert "nominal" not in margin_words(c)


def test_the_page_and_the_baseline_findings_use_those_words():
    from cmr_deploy.study.verdict import page

    c = {"name": "forward stairs_up", "grid": [0.0, 0.2, 0.5],
         "margin": {"passes_to": None, "fails_from": 0.0, "open_levels": []}}
    assert page._margin(c) == "fails at every level tried, from 0"
    assert compare._fmt_margin(c) == "fails at every level tried, from 0"
    assert page._margin({"name": "tracking flat, noise I"}) == "-"  # one level: no margin


@pytest.mark.process
def test_a_motion_policy_gets_the_clip_battery_end_to_end(tmp_path):
    """A clip's verdict at a smoke run's size (a BeyondMimic export built here): the clip under the noise
    cases and along the axes asked, no walker's traverse or start check, what was played and what its
    tracking error is in the JSON; a walker as its --baseline is one line, nothing written."""
    from support.onnx_models import beyondmimic_policy

    from cmr_deploy.study.verdict.battery import clip_battery

    policy = beyondmimic_policy(tmp_path / "bm.onnx")
    out = tmp_path / "v"
    r = run_verdict("--policy", policy, "-o", out, "--quick", "--axes", "push_mps", env=SMOKE)
    assert r.returncode == 0, r.stderr
    v = json.loads((out / "verdict.json").read_text())
    names = [c["name"] for c in v["checks"]]
    assert names == ["clip, noise I", "clip, noise III", "clip, noise V", "push_mps (high)"]
    assert v["motion"]["clip_frames"] == 150 and v["motion"]["played_s"] == 2.0  # a smoke run's 2 s
    assert "joint error" in v["motion"]["tracking_error"]
    assert all(lv["episodes"] for c in v["checks"] for lv in c["levels"])
    page = (out / "verdict.html").read_text()
    assert "A motion clip: its first 2 s of 3 s" in page and " rad (reference" in page
    assert {c.kind for c in clip_battery()} == {"tracking", "axis"}
    r = run_verdict("--policy", policy, "-o", tmp_path / "w", "--quick", "--baseline", SHIPPED, env=SMOKE)
    assert r.returncode == 2 and "a walker" in r.stderr and not (tmp_path / "w").exists()


@pytest.mark.process
@pytest.mark.slow  # a second clip battery at a smoke run's size, 10 s
def test_a_clip_policys_baseline_is_another_clip_policy(tmp_path):
    """Another clip policy as a clip's --baseline: the same battery run for it, baseline.json, the page's
    comparison (issue #60, item 3)."""
    from support.onnx_models import beyondmimic_policy

    policy = beyondmimic_policy(tmp_path / "bm.onnx")
    other = beyondmimic_policy(tmp_path / "zero.onnx", tracks=False)
    r = run_verdict("--policy", policy, "--baseline", other, "-o", tmp_path / "b", "--quick", "--axes", "push_mps",
                    env=SMOKE)
    assert r.returncode == 0 and "against zero: " in r.stdout, r.stderr
    b = json.loads((tmp_path / "b" / "baseline.json").read_text())
    assert b and (tmp_path / "b" / "verdict.html").read_text().count("zero") >= 1


@pytest.mark.process
@pytest.mark.slow  # two clip batteries at a smoke run's size, 20 s
def test_a_mimic_policys_baseline_plays_the_same_motion_file(tmp_path):
    """A mimic policy (its clip in --motion's file) against another mimic policy: the baseline's battery
    plays the same motion file (it had none, and its first episode failed inside the run)."""
    from support.onnx_models import mimic_policy

    onnx_file, yaml_file, csv = mimic_policy(tmp_path / "a")
    other, other_yaml, _ = mimic_policy(tmp_path / "b")
    r = run_verdict("--policy", onnx_file, "--contract", yaml_file, "--motion", csv, "--motion-fps", 60,
                    "--baseline", other, "--baseline-contract", other_yaml, "-o", tmp_path / "v", "--quick",
                    "--axes", "push_mps", env=SMOKE)
    assert r.returncode == 0 and "against policy: " in r.stdout, r.stderr
    assert json.loads((tmp_path / "v" / "baseline.json").read_text())["checks"]
