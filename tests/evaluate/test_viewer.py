"""Recordings as users see them: Rerun's web viewer in headless Chromium (Playwright driving the system
Chromium), campaign recordings with a tab per episode, and `--web` serving a live run."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from support import need
from support.helpers import perceptive_contract
from support.onnx_models import linear_policy
from test_record import read

from cmr_deploy.evaluate.web import free_port

# console lines of a headless machine that say nothing about the recording (as ../shared/tools/rrd_view.py)
NOISE = (
    "Software rasterizer",
    "Failed to load examples",
    "Failed to fetch",
    "ERR_NAME_NOT_RESOLVED",
    "Unhandled egui viewport command",
    "deprecated parameters",
    'values for "notebook"',
    'values for "persist"',
)


def sim2sim(*args, **kw):
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, **kw)


@pytest.fixture(scope="module")
def latent_policy(tmp_path_factory):
    c = perceptive_contract()
    rng = np.random.default_rng(0)
    d = tmp_path_factory.mktemp("viewer")
    return linear_policy(d / "cmr_test.onnx", c, latent_dim=8, weight=rng.normal(0, 0.01, (c.obs_dim, 29)))


def rerun_cli() -> list[str]:
    exe = shutil.which("rerun", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "rerun"]


def wait_for_port(port: int, seconds: float) -> None:
    import socket

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), 0.2):
                return
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"nothing listened on port {port} within {seconds:g} s")


def drawn_fraction(png: bytes) -> float:
    """Share of the robot view's region (1600 x 1000 viewport: x 50-650, y 350-750) that is not the
    viewer's white background: the terrain and robot drawn there."""
    import io

    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("L"), float)
    return float((a[350:750, 50:650] < 235).mean())


@pytest.mark.process
@pytest.mark.slow  # software rendering here takes 30-120 s to show the recording
def test_recording_opens_in_the_web_viewer_without_warnings(latent_policy, tmp_path):
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    need(chromium is not None, "no system Chromium (apt-get install chromium); .ci/run installs it")
    sync_playwright = pytest.importorskip("playwright.sync_api").sync_playwright
    rrd = tmp_path / "run.rrd"
    r = sim2sim("--policy", latent_policy, "--terrain", "stairs_up", "--episodes", 2, "--duration", 1.0, "--rrd", rrd)
    assert r.returncode == 0, r.stderr
    web, grpc = free_port(), free_port()
    server = subprocess.Popen(
        [
            *rerun_cli(),
            str(rrd),
            "--web-viewer",
            "--renderer",
            "webgl",
            "--web-viewer-port",
            str(web),
            "--port",
            str(grpc),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # the `rerun` launcher starts the viewer binary as a child: stop the group
    )
    logs: list[tuple[str, str]] = []
    try:
        wait_for_port(web, 60)
        url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp://127.0.0.1:{grpc}/proxy&renderer=webgl"
        with sync_playwright() as p:
            b = p.chromium.launch(
                executable_path=chromium,
                args=[
                    "--no-sandbox",
                    "--use-angle=swiftshader",
                    "--enable-unsafe-swiftshader",
                    "--ignore-gpu-blocklist",
                ],
            )
            page = b.new_page(viewport={"width": 1600, "height": 1000})
            page.on("console", lambda m: logs.append((m.type, m.text)))
            page.goto(url)
            # the condition, not a time: the robot's 3D view (top left) drawn with the recording's terrain;
            # before the data arrives that region is the viewer's white background (software rendering
            # here takes 30-60 s)
            shown, deadline = 0.0, time.monotonic() + 180
            while shown < 0.9 and time.monotonic() < deadline:
                time.sleep(2)
                shown = drawn_fraction(page.screenshot(path=str(tmp_path / "shot.png")))
            b.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    assert shown >= 0.9, f"the 3D view never showed the recording ({shown:.0%} of it drawn): {tmp_path / 'shot.png'}"
    assert logs, "the viewer printed nothing: did it load?"
    bad = [
        t.strip().splitlines()[0][:300]
        for k, t in logs
        if (k in ("error", "warning") or " WARN " in t or " ERROR " in t) and not any(n in t for n in NOISE)
    ]
    assert not bad, bad


@pytest.mark.process
def test_campaign_recording_has_every_episode(latent_policy, tmp_path):
    other = tmp_path / "naive_test.onnx"
    shutil.copy(latent_policy, other)
    rrd = tmp_path / "camp.rrd"
    r = sim2sim(
        "--policy", latent_policy, "--policy", other, "--terrain", "flat", "--terrain", "balance_beam",
        "--episodes", 1, "--duration", 0.3, "--workers", 2, "--rrd", rrd,
    )
    assert r.returncode == 0, r.stderr
    assert not list(tmp_path.glob(".camp.rrd*")), "parts and temporary files are gone"
    rows, static, _ = read(rrd)
    for k in range(4):  # 2 policies x 2 terrains x 1 episode
        assert rows[f"/episodes/{k:03d}/bodies/pelvis"] > 0
        assert rows[f"/episodes/{k:03d}/latent/values"] > 0
    assert any(p.startswith("/world/flat_d0p5_s0") for p in static)
    assert any(p.startswith("/world/balance_beam_d0p5_s0") for p in static)
    assert "/summary" in static
    from rerun.chunk import RrdReader

    assert RrdReader(str(rrd)).blueprints(), "the blueprint (a tab per episode) travels with the recording"


@pytest.mark.process
def test_web_serves_the_run_until_ctrl_c(latent_policy):
    port = free_port()
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.sim2sim import main; main()"]
    proc = subprocess.Popen(
        [*cmd, "--policy", str(latent_policy), "--episodes", "1", "--duration", "0.3", "--web", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # started with SIGINT ignored, as a script's background job is: Ctrl-C must still end the serving
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    try:
        err = ""
        deadline = time.time() + 60
        while "still serving" not in err and time.time() < deadline:
            line = proc.stderr.readline()
            if not line and proc.poll() is not None:
                break
            err += line
        assert "still serving" in err, err
        assert f"http://127.0.0.1:{port}/?url=" in err
        html = urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10).read()
        assert b"<html" in html.lower() or b"rerun" in html.lower()
        proc.send_signal(signal.SIGINT)
        out, rest = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err + rest
    assert "Traceback" not in err + rest and "tracking_error_lin" in out


def test_3d_view_holds_no_2d_entities_and_follows_the_pelvis():
    """The viewer reports a 2D entity inside a 3D view only on the view itself (a red icon), not on
    the console (checked: the old blueprint gave 0 console warnings), so the layout is checked here."""
    import rerun.blueprint as rrb

    from cmr_deploy.evaluate.record import TRACK, EpisodeTab, blueprint, episode_layout

    def views(node):
        for c in getattr(node, "contents", []) or []:
            if isinstance(c, rrb.View):
                yield c
            else:
                yield from views(c)

    lay = episode_layout(EpisodeTab("episodes/003", "cmr / flat / I / ep 3", "world/flat_d0p5_s0"))
    three_d = [v for v in views(lay) if isinstance(v, rrb.Spatial3DView)]
    assert len(three_d) == 1
    assert all(c.startswith(("world/flat_d0p5_s0/", "episodes/003/bodies/", "episodes/003/reference/",
                             "episodes/003/height_map/"))
               for c in three_d[0].contents)
    assert f"/episodes/003/bodies/pelvis/{TRACK}" in str(three_d[0].properties)
    names = [v.name for v in views(lay) if isinstance(v, rrb.TimeSeriesView)]
    assert {"tracking error", "joint power (W)", "action rate"} <= set(names)  # one unit per plot
    tabs = [EpisodeTab(f"episodes/{k:03d}", f"ep {k}") for k in range(3)]
    assert isinstance(blueprint(tabs).root_container, rrb.Tabs)


def test_bare_web_serves_on_port_9090(latent_policy, monkeypatch):
    """Issue #61: `--web` with no port (before another option, as users type it) serves on 9090. Rerun's
    servers are asked for 9090 and started on a free port instead (the suite must not take 9090 from
    anyone); the run streams to them, the URL printed names 9090, and the servers stop with the run."""
    from click.testing import CliRunner

    from cmr_deploy.cli.sim2sim import main
    from cmr_deploy.evaluate import record, web
    from cmr_deploy.study import sim2sim_run

    asked, served, servers = [], [], []

    def serve_web(port, grpc, bind):
        asked.append((port, bind))
        proc, uri = web.serve_web(free, grpc, bind)
        servers.append(proc)
        return proc, uri

    def serve_until_interrupted(url, echo):  # instead of waiting for Ctrl-C: is the viewer there?
        served.append((url, urllib.request.urlopen(f"http://127.0.0.1:{free}/", timeout=10).read()))

    free = free_port()
    monkeypatch.setattr(record, "serve_web", serve_web)
    monkeypatch.setattr(sim2sim_run, "serve_until_interrupted", serve_until_interrupted)
    r = CliRunner().invoke(main, ["--policy", str(latent_policy), "--web", "--episodes", "1", "--duration", "0.3"])
    assert r.exit_code == 0, r.output
    assert asked == [(9090, "127.0.0.1")]
    assert "Rerun web viewer: open http://127.0.0.1:9090/?url=" in r.output and "tracking_error_lin" in r.output
    (url, html), = served
    assert url.startswith("http://127.0.0.1:9090/") and (b"<html" in html.lower() or b"rerun" in html.lower())
    assert servers and all(p.poll() is not None for p in servers)  # stopped when the run closed its recording
