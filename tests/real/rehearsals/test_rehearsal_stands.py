"""Issue #53, item 3: every shipped export, armed at a zero command against cmr-robot-sim on flat ground,
stands for 60 s of policy and exits 0; judged on the wire by listeners of the test's own (the vendor's
decoder of LowState and LowCmd), not by the runtime's report or the emulator's truth."""

from __future__ import annotations

import numpy as np
import pytest
from support import ROOT
from support.dds import is_stiff, rehearsal

from cmr_deploy.real.dds import wire

SHIPPED = [f"{m}_g1_{dof}dof" for dof in (29, 12) for m in ("cmr", "him", "lcp", "naive")]
POLICY_S = 60.0
TILT_MAX = 0.5  # rad: a standing robot leans a few hundredths; the runtime's fall latch is far beyond this


def tilt(quaternion) -> float:
    """rad between the pelvis's z axis and the world's, from the IMU's quaternion (w, x, y, z)."""
    _, x, y, _ = quaternion
    return float(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))  # R[2, 2] = 1 - 2 (x^2 + y^2)


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_each_shipped_export_stands_60_s_armed_at_a_zero_command(name):
    """cmr-deploy --arm with no command script (a zero command: the remote's sticks centred) stands 60 s
    through the gantry's release: exit 0; every LowState the test's listener took from the policy's start
    on leans under TILT_MAX; and the LowCmd frames of those 60 s hold a pose (kp > 0), none damping."""
    policy = ROOT / "export" / f"{name}.onnx"
    assert policy.is_file(), f"{policy.name} is not shipped"
    run = rehearsal(("--terrain", "flat"),
                    ("--policy", policy, "--arm", "--duration", POLICY_S, "--height-map", "flat"),
                    listen=(wire.STATE_TOPIC, wire.CMD_TOPIC), emulator_s=POLICY_S + 40, timeout=150)
    r, state, cmd = run.run, run.listeners[wire.STATE_TOPIC], run.listeners[wire.CMD_TOPIC]
    assert r.returncode == 0, r.stderr[-2000:]
    timing = "; ".join(ln for ln in r.stdout.splitlines() if "missed ticks" in ln or "LowCmd sent" in ln)
    sent = np.asarray(cmd.sent, np.int64)  # the writer's clock: the listener's own scheduling adds nothing
    stiff = np.sort(sent[[is_stiff(c) for _, c in cmd.frames()]])
    assert stiff.size, "no frame held a pose"
    # the policy's 60 s are the last of the stiff frames (ramp and hold come before them, at 2 ms a frame)
    window = stiff[stiff >= stiff[-1] - int(POLICY_S * 1e9)]
    gap_ms = float(np.diff(window).max()) / 1e6
    # what the robot sees: a pose at least every watchdog period (50 ms; a loop stalled longer latches damping),
    # and nearly every 2 ms tick; ticks a loaded machine made the loop skip are counted in its summary (timing is
    # tools/bench/bench_deploy.py's to measure, not this test's), so the share asked of the wire is 90 %
    assert gap_ms < 50.0, f"{gap_ms:.1f} ms without a frame in the policy's {POLICY_S:.0f} s ({timing})"
    n = window.size
    assert n >= 0.9 * POLICY_S * 500, f"{n} stiff frames in the policy's {POLICY_S:.0f} s ({timing})"
    # the emulator's LowStates in that window, by its own writer's clock (the same host's realtime clock)
    taken = zip(state.sent, state.frames())
    leans = [tilt(m.imu_state.quaternion) for s, (_, m) in taken if window[0] <= s <= window[-1]]
    assert len(leans) >= 0.9 * POLICY_S * 500, f"{len(leans)} LowState samples taken in {POLICY_S:.0f} s"
    assert max(leans) < TILT_MAX, f"{name} leaned {max(leans):.2f} rad (a fall) while armed at a zero command"
