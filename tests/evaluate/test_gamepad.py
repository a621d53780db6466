"""The gamepad (`evaluate.gamepad`) through a stand-in device: a FIFO that speaks Linux's joystick protocol
(8-byte js_event records), as /dev/input/jsN does: the sticks as the G1 remote's (ly forward positive),
the buttons by the pad's layout, the deadzone, a record split across reads; a driver's command from the
sticks; no device: a one-line notice; a path that cannot be opened: a one-line error."""

from __future__ import annotations

import os

import numpy as np
import pytest
from support import ROOT

from cmr_deploy.core.errors import CmrError
from cmr_deploy.evaluate import gamepad
from cmr_deploy.evaluate.drive import Driver
from cmr_deploy.policy.commands import CommandRanges


@pytest.fixture
def device(tmp_path):
    """(path, write): a FIFO stand-in device, opened for reading by the code under test first."""
    path = tmp_path / "js0"
    os.mkfifo(path)
    pad = gamepad.Gamepad(str(path))
    w = os.open(path, os.O_WRONLY)

    def write(*events: tuple[int, int, int], split: int | None = None):
        data = b"".join(gamepad.EVENT.pack(1000, v, kind, n) for kind, n, v in events)
        os.write(w, data[:split] if split else data)
        return data[split:] if split else b""

    yield pad, write, w
    os.close(w)
    pad.close()


def test_sticks_and_buttons_as_the_remote(device):
    pad, write, w = device
    assert not pad.poll() and pad.sticks() == {"lx": 0.0, "ly": 0.0, "rx": 0.0, "ry": 0.0}
    write((gamepad.AXIS | gamepad.INIT, 0, 0), (gamepad.AXIS, 1, -16384), (gamepad.AXIS, 3, 32767),
          (gamepad.AXIS, 0, 1000), (gamepad.BUTTON, 7, 1), (gamepad.BUTTON, 0, 1))
    assert pad.poll()
    s = pad.sticks()
    assert s["ly"] == pytest.approx(0.5, abs=1e-4) and s["rx"] == pytest.approx(1.0) and s["lx"] == 0.0  # deadzone
    assert pad.held() == {"start", "A"}
    rest = write((gamepad.BUTTON, 0, 0), (gamepad.AXIS, 1, 0), split=11)  # a record cut in two reads
    pad.poll()
    os.write(w, rest)
    pad.poll()
    assert pad.held() == {"start"} and pad.sticks()["ly"] == 0.0


def test_the_sticks_command_the_viewer_as_the_remote_commands_the_robot(device):
    from cmr_deploy.evaluate.episodes import make_env
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy

    pad, write, _ = device
    pol = OnnxPolicy(ROOT / "export" / "cmr_g1_29dof.onnx")
    env = make_env(pol.contract, RunConfig(episodes=1), n=1)
    env.reset(0, 0.0)
    d = Driver(CommandRanges(vx=(-0.5, 1.0), vy=(-0.3, 0.3), yaw=(-0.5, 0.5)), env.dt, pad)
    write((gamepad.AXIS, 1, -16384), (gamepad.AXIS, 0, -32767), (gamepad.AXIS, 3, 16384))
    np.testing.assert_allclose(d.command(env), [0.5, 0.3, -0.25], atol=1e-4)  # vx = ly, vy = -lx, yaw = -rx
    assert d.events[-1]["command"] == d.cmd.tolist()


def test_no_gamepad_is_a_notice_and_a_bad_one_an_error(tmp_path, monkeypatch):
    said = []
    monkeypatch.setattr(gamepad.glob, "glob", lambda pattern: [])
    assert gamepad.find(None, said.append) is None and said == ["no gamepad found (/dev/input/js*): the keys only"]
    with pytest.raises(CmrError, match=r"--gamepad .*nope: cannot open it \(No such file or directory\)"):
        gamepad.find(str(tmp_path / "nope"), said.append)
