"""Running the emulator and the runtime as their own processes on loopback, each test on its own DDS
domain (derived from the test process so that parallel runs never meet), bounded in time."""

from __future__ import annotations

import contextlib
import itertools
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire

_next = itertools.count()


def domain() -> int:
    """A domain id no other test of this run uses: each xdist worker its own range of 32 (2..97), a
    fresh id per call within it, offset by the process id so that a parallel run is unlikely to meet.
    Below 102 on purpose: Cyclone's fixed port for domain D is 7400 + 250 D, which from D = 102 on lies
    in the kernel's ephemeral range (32768-60999), where another socket may hold it and the Domain
    fails to start ("Non specific error", seen once for domain 163)."""
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").lstrip("gw") or 0) % 3
    return 2 + 32 * worker + (os.getpid() + next(_next)) % 32


EMULATOR_NICE = -10  # the emulator plays the robot, whose own computer the test's other processes do not load


def emulator(dom: int, *args, duration: float = 10.0) -> subprocess.Popen:
    """cmr-robot-sim on domain `dom`, at nice -10 where allowed: beside another test's pair on two cores it
    would otherwise lag (its LowState 50 ms late: stale state), which a robot's own computer does not."""
    cmd = [sys.executable, "-c", "from cmr_deploy.cli.robot_sim import main; main()", "--domain", str(dom),
           "--duration", str(duration), *map(str, args)]
    return as_robot(subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))


def as_robot(p: subprocess.Popen) -> subprocess.Popen:
    """A process that plays the robot (an emulator, a peer) at nice EMULATOR_NICE where allowed."""
    with contextlib.suppress(OSError):  # not allowed: as it is
        os.setpriority(os.PRIO_PROCESS, p.pid, EMULATOR_NICE)
    return p


# cmr-deploy's watchdog on a run the loaded machine starved: the emulator sent no LowState for 50 ms (by
# receipt or by its tick), or cmr-deploy's own loop did not run for as long
STARVED = ("stale state: no new LowState tick for", "stale state: the newest LowState made",
           "loop stalled: no frame for")


def starved(stderr: str) -> bool:
    """Whether a cmr-deploy run ended on its watchdog (any of STARVED)."""
    return any(s in stderr for s in STARVED)


def unless_starved(rehearsal, tries: int = 3):
    """`rehearsal()` (a fresh emulator and cmr-deploy against it, returning a CompletedProcess or a tuple
    led by one) run again when cmr-deploy ended on the watchdog because the two loaded cores starved the
    emulator or the loop for 50 ms: that run says nothing of what the test asks (the watchdog did its job;
    tests/real/rehearsals/test_dds.py and test_stall.py test it), so it runs again; `tries` such runs fail."""
    for _ in range(tries):
        out = rehearsal()
        r = out[0] if isinstance(out, tuple) else out
        if not starved(r.stderr):
            return out
    return out


def _defaults(args) -> list[str]:
    """--wait 30 unless the test gives --wait: a loaded CI machine starts the emulator's process slowly."""
    return ["--wait", "30"] if "--wait" not in set(map(str, args)) else []


def deploy(dom: int, *args, timeout: float = 90.0, release: bool = True,
           prelude: str = "") -> subprocess.CompletedProcess:
    """cmr-deploy on domain `dom`; it waits up to 30 s for the emulator's first LowState (a loaded CI
    machine starts the emulator's process slowly) unless the test gives --wait itself; with `release`, it
    releases the emulator's motion control (active at its start, as on a G1) as a user would; `prelude`:
    Python run in cmr-deploy's process before it starts (a test's stand-in for a slow machine)."""
    wait = _defaults(args) + (["--release-motion-control"] if release else [])
    if "--log" not in map(str, args):  # never the default ./cmr-deploy.mcap inside the checkout
        wait += ["--log", str(Path(tempfile.mkdtemp(prefix="cmr-deploy-test-")) / "run.mcap")]
    cmd = [sys.executable, "-c", prelude + "from cmr_deploy.cli.deploy import main; main()", "--domain", str(dom),
           *wait, *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def rehearse(emulator_args: tuple, *deploy_args, duration: float = 20.0) -> subprocess.CompletedProcess:
    """An emulator with `emulator_args` on a fresh domain and, against it, cmr-deploy --arm for 1 s of policy
    after a short ramp and hold, with `deploy_args` (again where the machine starved it: `rehearsal`)."""
    return rehearsal(emulator_args, ("--arm", "--duration", 1, "--ramp", 0.5, "--hold", 0.5, *deploy_args),
                     emulator_s=duration).run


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

    from cmr_deploy.real.log.writer import POLICY_TOPIC, policy_step_from_cdr

    out: dict[str, list] = {"rt/lowstate": [], "rt/lowcmd": [], "rt/heightmap": [], "events": [], POLICY_TOPIC: []}
    layouts = {"rt/lowstate": wire.STATE_LAYOUT, "rt/lowcmd": wire.CMD_LAYOUT, "rt/heightmap": wire.HEIGHT_MAP_LAYOUT}
    with open(path, "rb") as f:
        for _, ch, msg in make_reader(f).iter_messages():
            if ch.topic == "events":
                out["events"].append((msg.log_time, json.loads(msg.data)))
            elif ch.topic == POLICY_TOPIC:
                out[POLICY_TOPIC].append((msg.log_time, policy_step_from_cdr(msg.data)))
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


class Live:
    """cmr-deploy as a background process (stdin given, e.g. a pseudo-terminal), its stderr read line by
    line, so a test can act when a state is entered."""

    def __init__(self, dom: int, *args, stdin=subprocess.DEVNULL):
        import threading

        wait = _defaults(args) + ["--release-motion-control"]
        cmd = [sys.executable, "-c", "from cmr_deploy.cli.deploy import main; main()", "--domain", str(dom),
               *wait, *map(str, args)]
        self.p = subprocess.Popen(cmd, stdin=stdin, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        self.lines: list[str] = []
        self._t = threading.Thread(target=lambda: self.lines.extend(iter(self.p.stderr.readline, "")), daemon=True)
        self._t.start()

    def wait_for(self, needle: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(needle in ln for ln in self.lines):
                return
            if self.p.poll() is not None:
                time.sleep(0.2)
                break
            time.sleep(0.02)
        self.close()  # a failed wait leaves no process running
        raise AssertionError(f"cmr-deploy never printed {needle!r}:\n" + "".join(self.lines))

    def close(self) -> None:
        """SIGTERM (cmr-deploy damps and closes its log), then SIGKILL if it has not ended within 10 s."""
        if self.p.poll() is None:
            self.p.terminate()
        try:
            self.p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        try:
            self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            self.p.wait()
        self._t.join(timeout=5)
        return self.p.returncode, "".join(self.lines)


_BUSES: dict = {}


def shared_bus(dom: int):
    """One `Bus` (Cyclone domain and participant on lo) per domain and process: a second Domain of one
    id in a process is refused, and the test's listeners and writers share it."""
    from cmr_deploy.real.dds.endpoints import Bus

    if dom not in _BUSES:
        _BUSES[dom] = Bus("lo", dom)
    return _BUSES[dom]


class WireListener:
    """A listener of the test's own on a topic: Cyclone DDS, every sample kept (KEEP_ALL), taken as the
    bytes on the wire with the time they were taken, decoded afterwards by the vendor's own deserializer
    (`frames()`), whose CRC the vendor's CRC class checks. It shares nothing with the runtime's reader,
    decoder or log; its topic is registered with the G1's types as the robot declares them
    (`cmr_deploy.real.dds.idl`: under Cyclone 11 the vendor's own classes carry other type information, which
    no peer of another process matches; tests/real/rehearsals/test_dds_versions.py)."""

    def __init__(self, dom: int, topic: str = wire.CMD_TOPIC):
        import threading

        from cyclonedds._clayer import ddspy_take
        from cyclonedds.qos import Policy, Qos
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        from unitree_sdk2py.idl.unitree_hg.msg.dds_ import LowCmd_, LowState_

        from cmr_deploy.real.dds import idl

        self.type = LowCmd_ if topic == wire.CMD_TOPIC else LowState_  # the vendor's decoder
        registered = idl.LowCmd_ if topic == wire.CMD_TOPIC else idl.LowState_
        self._dp = shared_bus(dom).participant
        self._r = DataReader(self._dp, Topic(self._dp, topic, registered), qos=Qos(Policy.History.KeepAll))
        self._take, self._ref = ddspy_take, self._r._ref
        self.raw: list[tuple[int, bytes]] = []
        self.sent: list[int] = []  # each sample's source timestamp (ns, the writer's realtime clock)
        self._run = True
        self._t = threading.Thread(target=self._loop, daemon=True)
        self._t.start()

    def _loop(self) -> None:
        while self._run:
            ret = self._take(self._ref, 0, 256)
            if not isinstance(ret, int) and ret:
                t = time.monotonic_ns()
                valid = [(data, info) for data, info in ret if info.valid_data]
                self.raw.extend((t, data) for data, _ in valid)
                self.sent.extend(info.source_timestamp for _, info in valid)
            time.sleep(0.0005)

    def stop(self) -> None:
        self._run = False
        self._t.join(timeout=5)

    def frames(self) -> list[tuple[int, object]]:
        """(monotonic ns taken, the vendor's message) for every sample, its CRC checked by the vendor's CRC."""
        from unitree_sdk2py.utils.crc import CRC

        crc, out = CRC(), []
        for t, data in self.raw:
            m = self.type.deserialize(data)
            assert m.crc == crc.Crc(m), "a frame on the wire with a bad CRC"
            out.append((t, m))
        return out

    def stamped(self) -> list[tuple[int, object]]:
        """(the writer's source timestamp, ns of its realtime clock, the vendor's message) for every sample:
        the order in which two processes wrote, which the times taken do not keep across two listeners
        (one listener's thread may wake late on a loaded machine and take a frame after its answer)."""
        return [(s, m) for s, (_, m) in zip(self.sent, self.frames())]


@dataclass
class Rehearsal:
    """A rehearsal's outcome: cmr-deploy's result, the test's listeners by topic (stopped), the emulator's
    stderr."""

    run: subprocess.CompletedProcess
    listeners: dict[str, WireListener]
    emulator_err: str


def rehearsal(emulator_args=(), deploy_args=(), *, listen=(), emulator_s: float = 30.0,
              timeout: float = 90.0) -> Rehearsal:
    """A fresh domain; the test's listeners on the `listen` topics, started first; cmr-robot-sim with
    `emulator_args` for `emulator_s` s and cmr-deploy with `deploy_args` against it; everything stopped
    afterwards; the whole run again when the loaded machine starved it (`unless_starved`)."""

    def once():
        d = domain()
        heard = {t: WireListener(d, t) for t in listen}
        p = emulator(d, *emulator_args, duration=emulator_s)
        try:
            r = deploy(d, *deploy_args, timeout=timeout)
        finally:
            err = stop(p)
            for h in heard.values():
                h.stop()
        return r, heard, err

    return Rehearsal(*unless_starved(once))


def arrays(m, n: int = len(G1_MOTORS)) -> dict[str, np.ndarray]:
    """A vendor LowCmd_'s (or LowState_'s) per-motor fields as arrays over the G1's motors."""
    ms = getattr(m, "motor_cmd", None) or m.motor_state
    keys = ("mode", "q", "dq", "kp", "kd", "tau") if hasattr(m, "motor_cmd") else ("mode", "q", "dq", "tau_est")
    return {k: np.array([getattr(x, k) for x in ms[:n]], float) for k in keys}


def _gains(c) -> dict[str, np.ndarray]:
    """mode, kp, kd per motor of a LowCmd: the vendor's message, or a wire record (the runtime's log)."""
    if hasattr(c, "motor_cmd"):
        return arrays(c)
    return {k: np.asarray(c["motor_cmd"][k][: len(G1_MOTORS)], float) for k in ("mode", "kp", "kd")}


def is_damping(c) -> bool:
    """A damping frame: every motor enabled, kp 0 and kd the damping the runtime states (safety.DAMPING_KD;
    a limp frame, kd 0, is not one, nor one whose damping was cut)."""
    from cmr_deploy.real.runtime.safety import DAMPING_KD

    a = _gains(c)
    return bool(np.all(a["mode"] == 1) and np.all(a["kp"] == 0) and np.all(np.abs(a["kd"] - DAMPING_KD) < 1e-6))


def is_stiff(c) -> bool:
    """A frame that holds a pose: some motor with kp > 0."""
    return bool(np.any(_gains(c)["kp"] > 0))
