"""Rerun recordings read back with Rerun's own reader: entity paths, row counts, latent size, interrupts."""

from __future__ import annotations

import collections
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402
from support.helpers import perceptive_contract  # noqa: E402
from support.onnx_models import linear_policy  # noqa: E402

from cmr_deploy.evaluate.episodes import evaluate, run_episode  # noqa: E402
from cmr_deploy.evaluate.record import RerunRecorder  # noqa: E402
from cmr_deploy.evaluate.run_config import RunConfig  # noqa: E402
from cmr_deploy.policy.onnx import OnnxPolicy  # noqa: E402
from cmr_deploy.sim.noise import NoiseConfig  # noqa: E402

LATENT = 8


def read(path):
    rows, static, widths = collections.Counter(), set(), {}
    for c in RrdReader(str(path)).store().stream():
        if c.is_static:
            static.add(c.entity_path)
            continue
        rows[c.entity_path] += c.num_rows
        if c.entity_path.endswith("latent/values"):
            rb = c.to_record_batch()
            widths["latent"] = len(rb.column("Scalars:scalars")[0])
    return rows, static, widths


@pytest.fixture
def latent_policy(tmp_path):
    return OnnxPolicy(linear_policy(tmp_path / "p.onnx", perceptive_contract(), latent_dim=LATENT))


def test_paths_rows_and_latent(latent_policy, tmp_path):
    path = tmp_path / "run.rrd"
    rec = RerunRecorder(rrd=path)
    cfg = RunConfig(episodes=2, duration=0.5, terrain="uneven", noise=NoiseConfig.from_case("III"))
    res = evaluate(latent_policy, cfg, recorder=rec)
    rec.close()
    assert path.is_file() and not list(tmp_path.glob(".*partial"))
    rows, static, widths = read(path)
    steps = [round(e["episode_length"] / 0.02) for e in res["episodes"]]
    for ep, n in enumerate(steps):
        root = f"/episodes/{ep:03d}"
        for sub in (
            "bodies/pelvis",
            "bodies/left_ankle_roll_link",
            "height_map/clean",
            "height_map/noisy",
            "velocity/vx/command",
            "velocity/yaw/measured",
            "joints/torque",
            "metrics/joint_power",
            "latent/values",
            "latent/bars",
            "latent/pca",
        ):
            assert rows[f"{root}/{sub}"] == n, (sub, rows[f"{root}/{sub}"], n)
        assert f"{root}/bodies/pelvis/pelvis_geom" in static
    assert widths["latent"] == latent_policy.latent_dim == LATENT
    assert any(p.startswith("/world/terrain") for p in static)
    assert "/summary" in static
    assert rows["/events"] >= 4  # start and end of each episode
    assert RrdReader(str(path)).blueprints(), "the default blueprint travels with the recording"


def test_interrupted_episode_is_flushed(latent_policy, tmp_path):
    path = tmp_path / "cut.rrd"
    rec = RerunRecorder(rrd=path)
    count = {"n": 0}

    def stop(env, obs, action, latent):
        count["n"] += 1
        if count["n"] == 11:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_episode(latent_env(latent_policy), latent_policy, RunConfig(duration=5.0), 0, on_step=stop, recorder=rec)
    rec.close()
    rows, _, _ = read(path)
    assert rows["/episodes/000/bodies/pelvis"] == 11
    assert rows["/episodes/000/latent/values"] == 11


def latent_env(policy):
    from cmr_deploy.sim.env import G1Env
    from cmr_deploy.sim.terrain import make_terrain

    return G1Env(policy.contract, make_terrain("flat"))


@pytest.mark.process
def test_cli_ctrl_c_leaves_a_valid_file(tmp_path):
    onnx_path = linear_policy(
        tmp_path / "p.onnx",
        perceptive_contract(),
        latent_dim=LATENT,
        weight=np.zeros((perceptive_contract().obs_dim, 29)),
    )
    path = tmp_path / "sig.rrd"
    cmd = [
        sys.executable,
        "-c",
        "from cmr_deploy.cli.sim2sim import main; main()",
        "--policy",
        str(onnx_path),
        "--episodes",
        "500",
        "--duration",
        "1.0",
        "--rrd",
        str(path),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while not list(tmp_path.glob(".sig.rrd.partial")) and time.time() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    rows, _, _ = read(path)
    assert rows["/episodes/000/bodies/pelvis"] > 0


def test_a_clips_episodes_send_the_blueprint_at_1_2_4_8_tabs(latent_policy, tmp_path, monkeypatch):
    """Eight clip episodes (record_clip's path) send the layout 4 times after the first empty one, as a
    walker's episodes do (it went out with every episode: O(N^2) layouts), and the file holds all eight."""
    env = latent_env(latent_policy)
    rec = RerunRecorder(rrd=tmp_path / "c.rrd")
    sent = []
    monkeypatch.setattr(rec.rec, "send_blueprint", lambda b: sent.append(len(rec.tabs)))
    pose = np.zeros((3, env.model.nbody, 7))
    pose[..., 3] = 1.0  # w x y z: upright
    for k in range(8):
        rec.clip_episode(k, env, f"clip {k}", {"": pose}, {"joint_error": np.zeros(3)})
    rec.close()
    assert sent == [1, 2, 4, 8]
    rows, _, _ = read(tmp_path / "c.rrd")
    assert {f"/episodes/{k:03d}/metrics/joint_error" for k in range(8)} <= set(rows)
