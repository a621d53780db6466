"""cmr-sim2sim --viewer (issue #54): a person drives a policy in MuJoCo's window. In a real window under
Xvfb with key presses sent by xdotool: Up five times walks the robot forward (the recorded distance),
Space stops it, K pushes it, the screenshot shows the robot; the results file's driven episode replays
bit for bit without a window. The keys' logic (`evaluate.drive`) on the one environment beside it;
without a display, one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from support import ROOT, TEACHER_ONNX, need
from support.helpers import assert_refused, invoke, keys, screenshot, window, xvfb

from cmr_deploy.core.robot_file import TEACHER_CONTRACT
from cmr_deploy.evaluate import drive
from cmr_deploy.policy.commands import CommandRanges

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"
# the window test drives Holosoma's teacher (../shared), which stands still at a zero command (0.005 m/s),
# so that "Space stops it" is the keys' finding and not a student's standing (issue #53)
TEACHER = ("--policy", TEACHER_ONNX, "--contract", TEACHER_CONTRACT)
SIM2SIM = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()"]


@pytest.fixture(scope="module")
def display():
    with xvfb() as d:
        yield d


@pytest.mark.process
@pytest.mark.slow  # a real window under Xvfb, 15-35 s: CI's slow part
def test_a_person_walks_stops_and_pushes_the_robot_and_the_episode_replays(display, tmp_path):
    need(TEACHER_ONNX.is_file(), "../shared's teacher is absent")
    out, again = tmp_path / "driven.json", tmp_path / "replayed.json"
    run = subprocess.Popen([*SIM2SIM, *TEACHER, "--viewer", "--episodes", "1", "--duration", "12",
                            "--metrics-out", out], env={**os.environ, "DISPLAY": display},
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        win = window(display)
        time.sleep(1.0)
        keys(display, win, *["Up"] * 5)
        time.sleep(2.5)
        keys(display, win, "k")
        time.sleep(2.5)
        shot = screenshot(display)
        keys(display, win, "space")
        _, err = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, err[-2000:]
    res = json.loads(out.read_text())
    events = res["driven"][0]["events"]
    commands = [e["command"] for e in events if "command" in e]
    assert commands == [[0.1, 0, 0], [0.2, 0, 0], [0.3, 0, 0], [0.4, 0, 0], [0.5, 0, 0], [0, 0, 0]], events
    pushes = [e for e in events if "push" in e]
    assert len(pushes) == 1 and np.linalg.norm(pushes[0]["push"]) == pytest.approx(drive.PUSH_MPS)
    assert res["episodes"][0]["distance"] > 0.3 and res["episodes"][0]["failure"] is None
    assert "velocity at the end" in err
    # walking, then stopped: the base's net speed over 2 s before Space and over the last 3 s, from the
    # episode replayed in-process step by step (its distance is the driven one's: the same episode)
    xy, distance = _replayed_path(res["driven"][0]["events"])
    assert distance == pytest.approx(res["episodes"][0]["distance"], abs=1e-9)
    up5, space = events[4]["step"], events[-1]["step"]  # the fifth Up (0.5 m/s) and Space
    k0 = up5 + 25  # half a second to speed up
    assert space - k0 >= 50, "the machine ran the window's episode too slowly to walk for a second"
    walking = np.linalg.norm(xy[space] - xy[k0]) / ((space - k0) * 0.02)  # m/s over the walk (20 ms steps)
    standing = np.linalg.norm(xy[-1] - xy[-151]) / 3.0  # the last 3 s
    assert walking > 0.25 and standing < 0.1, (walking, standing)
    assert res["provenance"]["commands"] == "driven"
    # the window showed the robot: shades of its lit capsules, not a flat background (6 colours without it)
    assert len(np.unique(shot.reshape(-1, 3), axis=0)) > 50 and shot.std() > 10
    r = subprocess.run([*SIM2SIM, *TEACHER, "--replay", out, "--duration", "12", "--metrics-out", again],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert json.loads(again.read_text())["episodes"] == res["episodes"]  # bit for bit


def _replayed_path(events: list[dict]) -> tuple[np.ndarray, float]:
    """The pelvis's planar world position after every step of the driven episode replayed (flat, seed 0,
    12 s: the window run's options), and the episode's distance metric."""
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.evaluate.episodes import make_env, run_episode
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy

    pol = OnnxPolicy(TEACHER_ONNX, read_contract_file(TEACHER_CONTRACT))
    cfg = RunConfig(episodes=1, duration=12.0, mode="driven")
    env = make_env(pol.contract, cfg, n=1)
    xy: list[np.ndarray] = []
    r = run_episode(env, pol, cfg, 0, on_step=lambda e, *_: xy.append(e.base_qpos[0, :2].copy()),
                    live=drive.Replay(events, None))
    return np.array(xy), r.metrics["distance"]


def test_the_keys_command_within_the_ranges_and_the_push_key_pushes():
    from cmr_deploy.evaluate.episodes import make_env
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy

    pol = OnnxPolicy(CMR)
    env = make_env(pol.contract, RunConfig(episodes=1), n=1)
    env.reset(0, 0.0)
    ranges = CommandRanges(vx=(-0.2, 0.25))
    d = drive.Driver(ranges, env.dt)
    for _ in range(4):
        d.key(drive.UP)
    d.key(drive.LEFT)
    assert d.command(env).tolist() == [0.25, 0.0, drive.YAW_STEP] and len(d.events) == 4  # clamped: 0.3 -> 0.25
    v0 = env.data.qvel[env.vadr : env.vadr + 2].copy()
    d.key(drive.KEY_K)
    d.key(drive.SPACE)
    assert d.command(env).tolist() == [0.0, 0.0, 0.0]
    dv = env.data.qvel[env.vadr : env.vadr + 2] - v0  # to the robot's left: +y at heading 0
    np.testing.assert_allclose(dv, [0.0, drive.PUSH_MPS], atol=1e-12)
    assert [sorted(e) for e in d.events[-2:]] == [["push", "step", "t"], ["command", "step", "t"]]
    d.key(drive.KEY_P)
    assert d.paused and not d.ended()
    d.key(drive.BACKSPACE)
    d.command(env)
    assert d.ended()


def test_without_a_display_the_viewer_says_so_in_one_line(tmp_path, monkeypatch):
    from cmr_deploy.cli.sim2sim import main as sim2sim

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "m.json"
    r = invoke(sim2sim, ["--policy", CMR, "--viewer", "--metrics-out", out])
    assert_refused(r, "--viewer needs a display", "--rrd", "xvfb-run")
    assert not out.exists()


def test_bad_replays_and_mixed_options_are_refused(tmp_path):
    from cmr_deploy.cli.sim2sim import main as sim2sim

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"driven": [{"index": 0, "steps": 10, "events": [{"step": 1, "command": [1, 2]}]}]}))
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--replay", bad]), "a driven episode is not")
    bad.write_text(json.dumps({"episodes": []}))
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--replay", bad]), "no driven episodes")
    bad.write_text("{")
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--replay", bad]), "not valid JSON")
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--commands", "driven"]), "give one")
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--replay", tmp_path / "none.json"]), "no such file")
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps({"driven": [{"index": 0, "steps": 10, "ended_by": "reset", "events": []}]}))
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--replay", ok, "--terrain", "flat", "--terrain", "uneven"]),
                   "one policy on one terrain")
    assert_refused(invoke(sim2sim, ["--policy", CMR, "--replay", ok, "--commands", "stand"]), "a person's")


@pytest.mark.process
@pytest.mark.slow  # a real window under Xvfb, about 10 s
def test_a_clip_plays_in_the_window_with_its_reference_and_the_same_metrics(display, tmp_path):
    """A motion clip (a BeyondMimic export built here) in MuJoCo's window: exit 0; the window shows two
    robots (the screenshot's robot-coloured pixels in two columns apart: the robot and its translucent
    reference 1 m beside it); and its episode's metrics are those of the same episode without a window."""
    from support.onnx_models import beyondmimic_policy

    policy = beyondmimic_policy(tmp_path / "bm.onnx", frames=250)
    watched, headless = tmp_path / "watched.json", tmp_path / "headless.json"
    args = ["--policy", policy, "--episodes", "1", "--duration", "3", "--seed", "5"]
    run = subprocess.Popen([*SIM2SIM, *map(str, args), "--viewer", "--metrics-out", watched],
                           env={**os.environ, "DISPLAY": display}, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True)
    try:
        window(display)
        shots = []
        for _ in range(4):  # the clip's hold and its first seconds (a loaded machine draws late)
            time.sleep(0.8)
            shots.append(screenshot(display).astype(int))
        out, err = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 0, err[-2000:]
    r = invoke(__import__("cmr_deploy.cli.sim2sim", fromlist=["main"]).main, [*args, "--metrics-out", headless])
    assert r.exit_code == 0, r.output
    a, b = (json.loads(p.read_text())["episodes"][0] for p in (watched, headless))
    assert a == b
    # below the on-screen text, the robots are the light pixels over the dark floor: the columns holding
    # them form two groups (the robot and its reference 1 m beside it), not one
    def groups(shot) -> int:
        h = shot.shape[0]
        light = shot[int(0.15 * h) : int(0.7 * h)].mean(-1) > 60
        cols = np.flatnonzero(light.sum(0) > 10)
        return 1 + int((np.diff(cols) > 15).sum()) if cols.size else 0

    seen = [groups(s) for s in shots]
    assert max(seen) >= 2, f"robot-like column groups in the window's screenshots: {seen}"
