"""cmr-report on a small campaign: tables with the best in bold, figures written."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from support import ROOT
from support.helpers import perceptive_contract, run_cli
from support.onnx_models import linear_policy

pytest.importorskip("matplotlib")
pytest.importorskip("sklearn")

from cmr_deploy.study.report.build import report
from cmr_deploy.study.report.tables import table  # noqa: E402


def test_table_bold_marks_the_best():
    def run(name, power, dist):
        return {
            "policy": name,
            "summary": {
                "joint_power": {"mean": power, "std": 1.0},
                "distance": {"mean": dist, "std": 0},
                "success": {"mean": 0.5, "std": 0.5},
            },
            "episodes": [{"fall_rate": 1.0}, {"fall_rate": 0.0}],
        }

    runs = [run("cmr_x", 10.0, 2.0), run("him_x", 20.0, 3.0)]
    md = table(runs, ["joint_power", "distance"], "t", rows_are_metrics=False)
    assert "| CMR | **10 +- 1** | 2 +- 0 | 1/2 | 0.50 |" in md
    assert "| HIM | 20 +- 1 | **3 +- 0** | 1/2 | 0.50 |" in md


@pytest.mark.process
def test_report_from_a_campaign(tmp_path):
    c = perceptive_contract()
    a, b = c.term_slices()["height_map"]
    w2 = np.zeros((c.obs_dim, 4))
    w2[a : a + 4] = np.eye(4)
    pols = [linear_policy(tmp_path / "cmr_t.onnx", c, latent_weight=w2), linear_policy(tmp_path / "naive_t.onnx", c)]
    out = tmp_path / "camp.json"
    args = [
        "--policy",
        pols[0],
        "--policy",
        pols[1],
        "--terrain",
        "flat",
        "--terrain",
        "uneven",
        "--episodes",
        1,
        "--duration",
        0.3,
    ]
    for case in ("I", "III", "IV", "V"):
        args += ["--noise-case", case]
    r = run_cli(*args, "--probe", "--metrics-out", out)
    assert r.returncode == 0, r.stderr
    probes = json.loads(out.read_text())["probe"]
    assert len(probes) == 8 and sorted({p["mode"] for p in probes}) == ["fresh", "impulse"]
    fwd = tmp_path / "fwd.json"
    r = run_cli(
        *args[:4], "--terrain", "stairs_up", "--difficulty", 0, "--difficulty", 1, "--commands", "forward",
        "--episodes", 2, "--duration", 0.3, "--noise-case", "I", "--metrics-out", fwd,
    )
    assert r.returncode == 0, r.stderr
    files = report([out, fwd], tmp_path / "rep", tsne_trajectories=2)
    names = {p.name for p in files}
    assert {
        "sim2sim.md",
        "noise_I.md",
        "noise_III.md",
        "forward.md",
        "success_vs_difficulty.png",
        "progress_by_terrain.png",
        "radar_noise_III.png",
        "latent_tsne.png",
        "latent_deviation.png",
        "latent_impulse.png",
        "probe.md",
    } <= names
    assert "Command Tracking Error" in (tmp_path / "rep" / "sim2sim.md").read_text()
    assert "| Falls |" in (tmp_path / "rep" / "sim2sim.md").read_text()
    fw = (tmp_path / "rep" / "forward.md").read_text()
    assert "## Terrain level, noise case I" in fw and "difficulty 0 | difficulty 1" in fw
    assert all(p.stat().st_size > 1000 for p in files if p.suffix == ".png")


def test_significance_marks_differences_beyond_two_standard_errors():
    from cmr_deploy.study.report.stats import difference
    from cmr_deploy.study.report.tables import significance_table

    a, b = [1.0, 1.1, 0.9, 1.0], [2.0, 2.1, 1.9, 2.0]
    d, se = difference(a, b)
    assert d == pytest.approx(-1.0) and se == pytest.approx(np.sqrt(2 * np.var(a, ddof=1) / 4))

    def run(policy, power, falls):
        eps = [{"joint_power": p, "fall_rate": f} for p, f in zip(power, falls)]
        return {
            "policy": policy,
            "terrain": "flat",
            "difficulty": 0.5,
            "noise": "I",
            "commands": "random",
            "episodes": eps,
        }

    md = significance_table(
        [
            run("cmr_x", a, [0, 0, 0, 0]),
            run("naive_x", b, [1, 1, 1, 1]),
            run("lcp_x", [1.0, 1.2, 0.8, 1.0], [0, 1, 0, 0]),
        ],
        metrics=("joint_power", "fall_rate"),
    )
    power = next(ln for ln in md.splitlines() if ln.startswith("| Joint Power"))
    assert "**CMR better**" in power.split("|")[2] and "within 2 se" in power.split("|")[3]
    assert "**CMR better**" in next(ln for ln in md.splitlines() if ln.startswith("| Fall Rate")).split("|")[2]


def test_envelope_margin_is_the_last_level_within_both_bounds(tmp_path):
    from cmr_deploy.study.report.envelope import envelope_outputs, levels, margin

    def run(level, falls, track):
        eps = [{"fall_rate": float(i < falls), "tracking_error_lin": track, "success": 0.0, "joint_power": 50.0}
               for i in range(16)]
        r = {"policy": "cmr_g1_29dof", "terrain": "flat", "difficulty": 0.5, "noise": "I", "commands": "random",
             "episodes": eps, "summary": {}}
        if level:
            r["perturb"] = {"action_latency_ms": level}
        return r

    runs = [run(0, 0, 0.30), run(40, 1, 0.33), run(80, 8, 0.60), run(120, 16, 0.9)]
    key = ("cmr_g1_29dof", ("flat", 0.5, "I", "random", "project"))
    assert margin(levels(runs)["action_latency_ms"][key], "action_latency_ms") == (None, 40)
    runs[1] = run(40, 0, 0.40)  # 1.33x the unperturbed tracking: fails
    assert margin(levels(runs)["action_latency_ms"][key], "action_latency_ms") == (None, 0)
    envelope_outputs(runs, tmp_path)
    assert (tmp_path / "envelope_action_latency_ms.png").is_file() and "| none |" in (
        tmp_path / "envelope.md"
    ).read_text()


def test_robot_models_side_by_side_with_two_se_differences(tmp_path):
    from cmr_deploy.study.report.build import robot_label
    from cmr_deploy.study.report.envelope import envelope_outputs, robot_models_table

    rng = np.random.default_rng(0)

    def run(model, power, track, falls=0, perturb=None):
        eps = [{"fall_rate": float(i < falls), "tracking_error_lin": track + 0.01 * rng.standard_normal(),
                "success": 1.0, "joint_power": power + rng.standard_normal()} for i in range(16)]
        r = {"policy": "cmr_g1_29dof", "terrain": "flat", "difficulty": 0.5, "noise": "I", "commands": "random",
             "episodes": eps, "summary": {}, "robot": model}
        return dict(r, perturb=perturb) if perturb else r

    other = robot_label({"file": "/somewhere/reference/g1/g1.xml", "sha256": "0123456789abcdef"})
    assert other == "g1.xml (01234567)" and robot_label({"file": "cmr_deploy default (g1.xml)", "sha256": "x"}) == (
        "project")
    assert robot_models_table([run("project", 50, 0.3)]) is None  # one model: no table
    runs = [run("project", 50, 0.3), run(other, 60, 0.3), run("project", 80, 0.9, 9, {"kp_scale": 0.5})]
    md = robot_models_table(runs)
    rows = [ln for ln in md.splitlines() if ln.startswith("| CMR")]
    assert len(rows) == 2 and "| project |" in rows[0] and other in rows[1]  # the perturbed run is no model's
    cells = [c.strip() for c in rows[1].split("|")]
    assert cells[6].endswith("*") is False and cells[8].startswith("+") and cells[8].endswith("*")  # power: 10 W
    written = envelope_outputs(runs, tmp_path)
    assert tmp_path / "robot_models.md" in written and tmp_path / "envelope.md" in written


def test_envelope_compares_cmr_with_each_baseline_level_by_level():
    from cmr_deploy.study.report.envelope import levels, method_differences

    rng = np.random.default_rng(1)

    def run(policy, level, track):
        eps = [{"fall_rate": 0.0, "tracking_error_lin": track + 0.01 * rng.standard_normal(), "success": 1.0,
                "joint_power": 50.0} for _ in range(16)]
        r = {"policy": policy, "terrain": "flat", "difficulty": 0.5, "noise": "I", "commands": "random",
             "episodes": eps, "summary": {}}
        return dict(r, perturb={"kp_scale": level}) if level != 1.0 else r

    runs = [run(p, lv, 0.3 + (0.1 if p.startswith("cmr") and lv == 0.7 else 0.0))
            for p in ("cmr_g1_29dof", "him_g1_29dof", "ppo_g1_29dof", "him_g1_12dof") for lv in (1.0, 0.7)]
    md = method_differences(levels(runs))
    rows = [ln for ln in md.splitlines() if ln.startswith("| cmr_")]
    assert len(rows) == 2 and all("him_g1_29dof" in r for r in rows)  # not the teacher, not another family
    track = next(r for r in rows if "tracking_error_lin" in r).split("|")
    assert track[3].strip() == "2" and track[5].strip() == "kp_scale 0.7" and track[4].strip() == "-"


@pytest.mark.process
def test_a_users_policy_reports_as_it_ran(tmp_path, monkeypatch):
    """A policy with no cmr_contract metadata, run with --contract: cmr-report reads the contract from the
    results' provenance (it stopped at the t-SNE before), leaves out the CMR-against-students section,
    words the falls rule for the episodes run, labels the figure's policy unambiguously; a report that fails
    leaves no folder behind."""
    from support import ROOT

    from cmr_deploy.core import contract as C
    from cmr_deploy.core.errors import CmrError
    from cmr_deploy.study.report import build

    toml = ROOT / "examples" / "contracts" / "isaaclab_g1_29dof_history.toml"
    c = C.load_toml(toml)
    pol = linear_policy(tmp_path / "policy.onnx", None, obs_dim=c.obs_dim, act_dim=len(c.action_joints))
    res = tmp_path / "sweep.json"
    r = run_cli("--policy", pol, "--contract", toml, "--sweep", "action_latency_ms=0,40", "--episodes", 2,
                "--duration", 0.5, "--metrics-out", res)
    assert r.returncode == 0, r.stderr
    rep = tmp_path / "rep"
    written = report([res], rep)
    env = (rep / "envelope.md").read_text()
    assert "CMR against the other students" not in env
    assert "at most 0 of 2" in env and "cannot show a fall rate <= 1 in 16" in env
    assert (rep / "envelope_action_latency_ms.png").is_file() and all(p.parent == rep for p in written)
    from cmr_deploy.study.report.envelope import policy_label

    assert policy_label("cmr_g1_12dof", ("flat", 0.5, "I", "random", "project")) != policy_label(
        "cmr_g1_29dof", ("flat", 0.5, "I", "random", "project"))

    def boom(*_a, **_k):
        raise CmrError("a figure failed")

    monkeypatch.setattr(build, "envelope_outputs", boom)
    with pytest.raises(CmrError, match="a figure failed"):
        report([res], tmp_path / "rep2")
    assert not (tmp_path / "rep2").exists() and not list(tmp_path.glob(".rep2.*"))


def test_clip_results_make_the_clips_table_and_a_bad_one_is_one_line(tmp_path):
    """Two clip runs (a BeyondMimic export built here, without noise and under noise III with pushes) give
    clips.md, a row each with its setting and the figures cmr-sim2sim wrote; a motion results file
    without its summary is one line, exit 2, and no report."""
    from support.helpers import assert_refused, invoke
    from support.onnx_models import beyondmimic_policy

    from cmr_deploy.cli.report import main
    from cmr_deploy.cli.sim2sim import main as sim2sim

    bm = beyondmimic_policy(tmp_path / "bm.onnx")
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    assert invoke(sim2sim, ["--policy", bm, "--episodes", 2, "--duration", 1, "--metrics-out", a]).exit_code == 0
    r = invoke(sim2sim, ["--policy", bm, "--episodes", 2, "--duration", 1, "--noise-case", "III", "--perturb",
                         "push_mps=0.5", "--perturb", "push_interval_s=1", "--metrics-out", b])
    assert r.exit_code == 0, r.output
    paths = report([a, b], tmp_path / "rep")
    md = (tmp_path / "rep" / "clips.md").read_text()
    assert [p.name for p in paths] == ["clips.md"]
    rows = [ln for ln in md.splitlines() if ln.startswith("| bm.onnx")]
    assert len(rows) == 2 and "noise III, push_mps=0.5, push_interval_s=1" in rows[1] and "BeyondMimic" in rows[0]
    got = json.loads(a.read_text())["summary"]
    assert f"{got['joint_pos_error_rad']['mean']:.3f} ± {got['joint_pos_error_rad']['se']:.3f}" in rows[0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({k: v for k, v in json.loads(a.read_text()).items() if k != "summary"}))
    assert_refused(invoke(main, [a, bad, "-o", tmp_path / "rep2"]), "summary")
    assert not (tmp_path / "rep2").exists()


@pytest.mark.process
def test_the_tsnes_trajectories_run_under_the_noise_case_asked(tmp_path):
    """cmr-report --tsne-noise: the t-SNE's latents come from trajectories under that case (the paper's
    figure is under noise); the same seed under case I and case V gives other latents; an unknown case is
    refused before anything is written."""
    from cmr_deploy.study.report.figures import latent_trajectories

    cmr = str(ROOT / "export" / "cmr_g1_29dof.onnx")
    a, b = (latent_trajectories(cmr, 1, duration=0.3, noise=c)[0] for c in ("I", "V"))
    assert a.shape == b.shape and not np.allclose(a, b)
    r = subprocess.run([sys.executable, "-c", "from cmr_deploy.cli.report import main; main()", "x.json",
                        "--tsne-noise", "VI", "-o", str(tmp_path / "r")], capture_output=True, text=True)
    assert r.returncode == 2 and "VI" in r.stderr and not (tmp_path / "r").exists()
