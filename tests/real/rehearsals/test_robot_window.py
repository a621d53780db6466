"""cmr-robot-sim --viewer (issue #54): the emulated G1 in MuJoCo's window under Xvfb while cmr-deploy drives
it over DDS, the keyboard as the wireless remote (key presses sent by xdotool) and the gantry on keys:
S, A and Q move cmr-deploy through ramp, policy and exit as the remote's start, A and select; a gamepad
(a stand-in device: a FIFO speaking Linux's joystick protocol) puts the left stick forward in the
LowState the test's own listener reads; 8 raises the gantry (the emulator's true pelvis
height rises), 9 lets the robot go; the window shows the robot."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest
from support import ROOT
from support.dds import Live, WireListener, domain, emulator, stop
from support.helpers import keys, screenshot, window, xvfb

from cmr_deploy.evaluate import gamepad
from cmr_deploy.real.dds import wire

CMR = ROOT / "export" / "cmr_g1_29dof.onnx"


@pytest.mark.slow  # a real window under Xvfb, 15-35 s: CI's slow part
def test_the_keyboard_is_the_remote_and_the_gantry_is_on_keys(tmp_path, monkeypatch):
    truth, pad = tmp_path / "truth.json", tmp_path / "js0"
    os.mkfifo(pad)
    with xvfb() as disp:
        monkeypatch.setenv("DISPLAY", disp)
        d = domain()
        states = WireListener(d, wire.STATE_TOPIC)
        p = emulator(d, "--viewer", "--gamepad", pad, "--truth", truth, "--height-map", "none", duration=60)
        try:
            win = window(disp)
            stick = os.open(pad, os.O_WRONLY)  # the emulator has it open by now
            live = Live(d, "--policy", CMR, "--height-map", "flat", "--ramp", 0.5, "--log", tmp_path / "r.mcap")
            live.wait_for("state waiting -> damping")
            time.sleep(1.0)
            keys(disp, win, "8", "8")  # the gantry 0.1 m up
            time.sleep(1.5)
            keys(disp, win, "s")
            live.wait_for("damping -> ramp (start pressed)")
            live.wait_for("ramp -> hold")
            keys(disp, win, "a")
            live.wait_for("hold -> policy (A pressed)")
            os.write(stick, gamepad.EVENT.pack(0, -16384, gamepad.AXIS, 1))  # the left stick half forward
            time.sleep(0.5)
            shot = screenshot(disp)
            keys(disp, win, "9")  # let go
            time.sleep(1.5)
            keys(disp, win, "q")
            rc, err = live.finish()
            os.close(stick)
        finally:
            emu_err = stop(p)
            states.stop()
    assert rc == 0 and "select pressed" in err, err
    remotes = [wire.read_remote(np.frombuffer(bytes(m.wireless_remote), np.uint8)) for _, m in states.frames()]
    assert 0.45 < max(r["ly"] for r in remotes) < 0.55, emu_err[-800:]  # the pad's stick at +0.5
    bits = {b for r in remotes for b, k in wire.BUTTONS.items() if r["buttons"] >> k & 1}
    assert {"start", "A", "select"} <= bits, bits
    t = json.loads(truth.read_text())
    lift, h = t["gantry"], np.array(t["height"])
    raised = [i for i, x in enumerate(lift) if x is not None and x > 0.09]
    assert raised and lift[0] == 0.0, lift[:5]  # held at first, then raised 0.1 m by the keys
    first = next(i for i, x in enumerate(lift) if x is not None and x > 0.01)  # the first press
    before = h[max(first - 10, 0) : first].mean()  # the 0.2 s before it (the limp robot sagging on the gantry)
    assert h[raised[0] : raised[0] + 50].max() > before + 0.03  # the pelvis went up with it (within 1 s)
    assert lift[-1] is None  # let go by key 9
    assert len(np.unique(shot.reshape(-1, 3), axis=0)) > 50  # the robot drawn, not a flat background



@pytest.mark.slow  # five windows under Xvfb, 5-10 s each: CI's slow part
def test_the_window_closes_before_the_emulator_exits(monkeypatch):
    """cmr-robot-sim --viewer that ends by itself (--duration 3) exits 0, five times: its window's threads
    end before the interpreter does (before, MuJoCo's viewer thread was torn down with its GL context at
    exit: a segfault in 3 of 6 such runs)."""
    codes = []
    with xvfb() as disp:
        monkeypatch.setenv("DISPLAY", disp)
        for _ in range(5):
            p = emulator(domain(), "--viewer", "--height-map", "none", duration=3)
            _, err = p.communicate(timeout=60)
            codes.append((p.returncode, err[-300:]))
    assert all(c == 0 for c, _ in codes), codes

def test_without_a_display_the_window_says_so_in_one_line(tmp_path, monkeypatch):
    from support.helpers import assert_refused, invoke

    from cmr_deploy.cli.robot_sim import main as robot_sim

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    truth = tmp_path / "t.json"
    assert_refused(invoke(robot_sim, ["--viewer", "--duration", 1, "--truth", truth]), "--viewer needs a display")
    assert not truth.exists()
    assert_refused(invoke(robot_sim, ["--gamepad", tmp_path / "js0", "--duration", 1]), "give --viewer with it")
