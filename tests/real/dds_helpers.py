"""Running the emulator and the runtime as their own processes on loopback, each test on its own DDS
domain (derived from the test process so that parallel runs never meet), bounded in time."""

from __future__ import annotations

import itertools
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cmr_deploy.real import wire

_next = itertools.count()


def domain() -> int:
    """A domain id no other test of this run uses: each xdist worker its own range of 40 (100..219), a
    fresh id per call within it, offset by the process id so that a parallel run is unlikely to meet."""
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw") or 0) % 3
    return 100 + 40 * worker + (os.getpid() + next(_next)) % 40


def emulator(dom: int, *args, duration: float = 10.0) -> subprocess.Popen:
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.robot_sim import main; main()", "--domain", str(dom),
           "--duration", str(duration), *map(str, args)]  # fmt: skip
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def deploy(dom: int, *args, timeout: float = 90.0) -> subprocess.CompletedProcess:
    """cmr-deploy on domain `dom`; it waits up to 30 s for the emulator's first LowState (a loaded CI
    machine starts the emulator's process slowly) unless the test gives --wait itself."""
    wait = [] if "--wait" in map(str, args) else ["--wait", "30"]
    if "--log" not in map(str, args):  # never the default ./cmr-deploy.mcap inside the checkout
        wait += ["--log", str(Path(tempfile.mkdtemp(prefix="cmr-deploy-test-")) / "run.mcap")]
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(dom),
           *wait, *map(str, args)]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def rehearse(emulator_args: tuple, *deploy_args, duration: float = 20.0) -> subprocess.CompletedProcess:
    """An emulator with `emulator_args` on a fresh domain and, against it, cmr-deploy --arm for 1 s of policy
    after a short ramp and hold, with `deploy_args`."""
    d = domain()
    p = emulator(d, *emulator_args, duration=duration)
    try:
        return deploy(d, "--arm", "--duration", 1, "--ramp", 0.5, "--hold", 0.5, *deploy_args)
    finally:
        stop(p)


def stop(p: subprocess.Popen) -> str:
    if p.poll() is None:
        p.terminate()
    try:
        _, err = p.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
    return err


def read_log(path: Path) -> dict[str, list]:
    """(monotonic ns, record or event) per channel of a cmr-deploy MCAP log."""
    import json

    from mcap.reader import make_reader

    out: dict[str, list] = {"rt/lowstate": [], "rt/lowcmd": [], "rt/heightmap": [], "events": []}
    layouts = {"rt/lowstate": wire.STATE_LAYOUT, "rt/lowcmd": wire.CMD_LAYOUT, "rt/heightmap": wire.HEIGHT_MAP_LAYOUT}
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages():
            if ch.topic == "events":
                out["events"].append((msg.log_time, json.loads(msg.data)))
            else:
                out[ch.topic].append((msg.log_time, layouts[ch.topic].from_cdr(msg.data)))
    return out


def wait_for_states(bus, seconds: float, start_within: float = 60.0) -> list[np.ndarray]:
    """The LowStates of `seconds` from the first one (which must come within `start_within` s: the
    emulator's process starts, imports MuJoCo and builds its model first)."""
    r = bus.reader(wire.STATE_TOPIC)
    got, t_end = [], time.monotonic() + start_within
    while not got and time.monotonic() < t_end:
        x = r.take()
        if x is not None:
            got.append(x[0])
        time.sleep(0.001)
    t_end = time.monotonic() + seconds
    while got and time.monotonic() < t_end:
        x = r.take()
        if x is not None:
            got.append(x[0])
        time.sleep(0.0005)
    return got
