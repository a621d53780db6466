"""The emulator on the wire: the command-to-state delay and the IMU's attitude bias as a vendor-made
frame meets them (its conformance in-process: tests/real/test_emulator.py)."""

from __future__ import annotations

import time

import mujoco
import numpy as np
import pytest
from support.dds import WireListener, arrays, domain, emulator, shared_bus, stop

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire

N = len(G1_MOTORS)


def vendor_damping_frame(mode_machine: int = 5) -> bytes:
    """A damping LowCmd made with the vendor's type, CRC and serializer."""
    from unitree_sdk2py.idl.default import unitree_hg_msg_dds__LowCmd_
    from unitree_sdk2py.utils.crc import CRC

    m = unitree_hg_msg_dds__LowCmd_()
    m.mode_machine = mode_machine
    for mc in m.motor_cmd[:N]:
        mc.mode, mc.kp, mc.kd = 1, 0.0, 8.0
    m.crc = CRC().Crc(m)
    return m.serialize()


def first_response(perturb: tuple[str, ...]) -> tuple[float, dict[int, np.ndarray]]:
    """An emulator with `--perturb` args; one vendor-made damping frame written to it: (ms from writing it
    to the first LowState reporting the motors enabled, {tick: reported attitude quaternion} before it:
    the G1 hanging limp, the same physics whatever the perturbation's wire-level axes)."""
    d = domain()
    bus = shared_bus(d)
    states = WireListener(d, wire.STATE_TOPIC)
    w = bus.writer(wire.CMD_TOPIC)
    p = emulator(d, "--motion-control", "released", *[a for x in perturb for a in ("--perturb", x)], duration=30)
    try:
        deadline = time.monotonic() + 60
        while not states.raw and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.5)
        t_write = time.monotonic_ns()
        w.write_bytes(vendor_damping_frame())
        time.sleep(0.5)
    finally:
        stop(p)
        states.stop()
    frames = states.frames()
    t_on = next(t for t, m in frames if t > t_write and arrays(m)["mode"][0] == 1)
    before = {int(m.tick): np.array(m.imu_state.quaternion, float) for t, m in frames if t < t_write}
    return (t_on - t_write) / 1e6, before


@pytest.mark.slow
def test_latency_delay_and_attitude_bias_on_the_wire():
    """As a controller sees them: a command takes effect action_latency_ms after it is written and its
    effect is reported obs_delay_ms later again; the attitude at rest on the gantry is off by the bias."""
    base_ms, base = first_response(())
    late_ms, late = first_response(("action_latency_ms=40", "obs_delay_ms=20", "orientation_bias_rad=0.1"))
    assert 0 <= base_ms <= 10, base_ms
    assert 60 <= late_ms <= 72, late_ms  # 40 + 20 ms, a 2 ms step and the loopback hop
    common = sorted(set(base) & set(late))[-100:]
    assert len(common) > 50
    for k in common:  # the reported attitude is the true one (the unbiased run's) rotated by the bias
        err = np.zeros(3)
        mujoco.mju_subQuat(err, late[k], base[k])
        assert np.linalg.norm(err) == pytest.approx(0.1, abs=1e-4), k
