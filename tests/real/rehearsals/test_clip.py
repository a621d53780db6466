"""Issue #60, item 4: cmr-deploy plays a motion clip (holosoma's PPO dance, ../shared/motion) against
cmr-robot-sim: --arm ramps to the clip's first frame and holds it, the policy holds that frame for
--clip-hold, plays the clip a frame per control period, holds its end (or returns to the stand) for
--clip-end-s, then damps. Judged on the wire by the test's own listeners (the vendor's decoders) and by
the run's log of each step's frame."""

from __future__ import annotations

import numpy as np
import pytest
from support import SHARED, need
from support.dds import arrays, is_stiff, read_log, rehearsal

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire
from cmr_deploy.real.log.writer import POLICY_TOPIC

DANCE = SHARED / "motion" / "ppo_g1_29dof_dancing.onnx"
FALL_TILT = 1.0  # rad: the simulator's fall rule (roll or pitch beyond 1 rad); the dance leans about half that


@pytest.fixture(scope="module")
def dance():
    need(DANCE.is_file(), "../shared/motion/ppo_g1_29dof_dancing.onnx is absent")
    from cmr_deploy.policy.motion import Clip
    from cmr_deploy.policy.onnx import OnnxPolicy

    p = OnnxPolicy(DANCE)
    return p, Clip(p.session, p.contract, "dance")


def reference(clip, frame: int) -> np.ndarray:
    return clip.step(np.zeros(clip.c.obs_dim, np.float32), frame)[1]["joint_pos"]


def tilt(m) -> float:
    """rad between the pelvis's z axis and the world's, from a LowState's IMU quaternion (w, x, y, z)."""
    _, x, y, _ = m.imu_state.quaternion
    return float(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))  # R[2, 2] = 1 - 2 (x^2 + y^2)


def play(tmp_path, *args, seconds: float, timeout: float = 120.0):
    """The dance with --arm and `args` against a fresh emulator (again where the machine starved it): (the
    run, its log, LowCmd and LowState listeners)."""
    log = tmp_path / "run.mcap"
    r = rehearsal(("--terrain", "flat"), ("--policy", DANCE, "--arm", "--log", log, *args),
                  listen=(wire.CMD_TOPIC, wire.STATE_TOPIC), emulator_s=seconds + 40, timeout=timeout)
    return r.run, read_log(log), r.listeners[wire.CMD_TOPIC], r.listeners[wire.STATE_TOPIC]


def runs(q: np.ndarray, n: int) -> list[np.ndarray]:
    """The poses held for at least n frames in a row, in order (hold's frames repeat one target)."""
    out, start = [], 0
    for i in range(1, len(q) + 1):
        if i == len(q) or not np.array_equal(q[i], q[start]):
            if i - start >= n:
                out.append(q[start])
            start = i
    return out


@pytest.mark.parametrize("end", ["hold", "stand"])
def test_a_short_clip_ramps_to_its_first_frame_plays_its_frames_and_ends_as_asked(tmp_path, dance, end):
    """2 s of the clip: the hold's frames are the clip's first frame; the log's frames are frame 0 for the
    first --clip-hold, then 1, 2, ... 99 one per step; at the end the policy tracks frame 99 (hold) or the
    targets reach the contract's default pose (stand); then damping and exit 0."""
    policy, clip = dance
    c = policy.contract
    r, log, cmd, _ = play(tmp_path, "--duration", 2, "--ramp", 0.5, "--hold", 0.5, "--clip-hold", 0.5, "--clip-end",
                          end, "--clip-end-s", 0.5, seconds=10)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "state policy -> clip_end (the clip's 100 frames played)" in r.stderr
    assert "state ramp -> hold (--arm: at the clip's first frame)" in r.stderr
    frames = [f for _, (_, f, _, _) in log[POLICY_TOPIC]]
    played = frames[frames.index(1) - 1:]
    assert frames[: frames.index(1)] == [0] * (frames.index(1)) and 24 <= frames.index(1) <= 27  # 0.5 s at 50 Hz
    assert played[:100] == list(range(100))
    tail = played[100:]
    assert tail == [99] * len(tail) and (len(tail) >= 20 if end == "hold" else not tail)
    motors = [G1_MOTORS.index(j) for j in c.joint_names]
    frames = cmd.frames()
    is_s = np.array([is_stiff(m) for _, m in frames])
    stiff = np.array([arrays(m)["q"] for (_, m), s in zip(frames, is_s) if s])
    held = runs(stiff[:, motors], 200)  # the hold: 0.5 s of one target, 250 frames
    assert held, "no pose held for 200 frames"
    np.testing.assert_allclose(held[0], reference(clip, 0), atol=1e-4)
    if end == "stand":
        # the ramp's last frame, sent a tick (or, after a stall of the loaded machine, a few) before the
        # first damping frame: within that time's share of the 0.5 s way, 2e-3 rad per 2 ms tick
        last = int(np.flatnonzero(is_s)[-1])
        ticks = max(1.0, (cmd.sent[last + 1] - cmd.sent[last]) / 2e6)
        np.testing.assert_allclose(stiff[-1, motors], c.default_pos, atol=2e-3 * ticks)


@pytest.mark.slow  # a real-time DDS rehearsal: the whole clip, 131 s, and its start and end
def test_the_whole_clip_plays_on_the_emulator_without_a_fall(tmp_path, dance):
    """The whole PPO clip with cmr-deploy's defaults (ramp 2 s, hold 1 s, clip hold 1 s, end held 2 s):
    exit 0; every LowState the listener took while the frames held a pose leans under FALL_TILT; and the
    robot tracks the clip: its joints, on the wire, at each step's tick, are on average under half as far
    from the frame it was shown as the clip's first pose is (a robot that stood still would score 1)."""
    policy, clip = dance
    c = policy.contract
    r, log, cmd, state = play(tmp_path, seconds=150, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert f"the clip's {clip.frames} frames played" in r.stderr
    stiff = np.sort(np.asarray(cmd.sent, np.int64)[[is_stiff(m) for _, m in cmd.frames()]])
    states = [(s, m) for s, (_, m) in zip(state.sent, state.frames()) if stiff[0] <= s <= stiff[-1]]
    assert len(states) > 0.8 * (stiff[-1] - stiff[0]) / 2e6
    lean = max(tilt(m) for _, m in states)
    assert lean < FALL_TILT, f"the robot leaned {lean:.2f} rad while stiff"
    by_tick = {int(m.tick): m for _, m in states}
    motors = [G1_MOTORS.index(j) for j in c.joint_names]
    steps = [(t, f) for _, (t, f, _, _) in log[POLICY_TOPIC] if t in by_tick and f > 0]
    assert len(steps) > 0.9 * clip.frames
    shown = {f: reference(clip, f - 1) for f in {f for _, f in steps}}  # each step observes the last one's frame
    q = np.array([arrays(by_tick[t])["q"][motors] for t, _ in steps])
    ref = np.array([shown[f] for _, f in steps])
    err = float(np.abs(q - ref).mean())
    still = float(np.abs(reference(clip, 0) - ref).mean())
    assert err < 0.5 * still, f"joints {err:.3f} rad from the clip on the wire; standing still: {still:.3f}"


@pytest.mark.parametrize("fmt", ["beyondmimic", "unitree_rl_lab"])
def test_an_exported_clip_drives_its_joints_by_name(tmp_path, fmt):
    """A BeyondMimic export (154 wide, Isaac Lab's joint order in its metadata, the clip in the model) and
    a unitree_rl_lab mimic policy (a plain ONNX, its deploy.yaml, a 60 fps motion CSV in SDK order), each
    commanding the clip's joints (shoulders rolling out 0.4 rad at 0.5 Hz), for 2 s: exit 0, and on the wire
    the swing is on the SDK's shoulder_roll motors, every other motor held at its default (joints by name)."""
    from support.onnx_models import beyondmimic_policy, mimic_policy

    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy

    if fmt == "beyondmimic":
        policy, extra = beyondmimic_policy(tmp_path / "bm154.onnx"), []
        c = OnnxPolicy(policy).contract
    else:
        policy, yaml_file, csv = mimic_policy(tmp_path / "mimic")
        extra = ["--contract", yaml_file, "--motion", csv, "--motion-fps", 60]
        c = OnnxPolicy(policy, read_contract_file(yaml_file)).contract

    run = rehearsal(("--terrain", "flat"), ("--policy", policy, *extra, "--arm", "--duration", 2, "--ramp", 0.5,
                                             "--hold", 0.5, "--clip-hold", 0.2, "--clip-end-s", 0.2),
                    listen=(wire.CMD_TOPIC,), emulator_s=40)
    r, cmd = run.run, run.listeners[wire.CMD_TOPIC]
    assert r.returncode == 0, r.stderr[-2000:]
    q = np.array([arrays(m)["q"] for _, m in cmd.frames() if is_stiff(m)])
    default = np.zeros(len(G1_MOTORS))
    default[[G1_MOTORS.index(j) for j in c.joint_names]] = c.default_pos
    swing = {G1_MOTORS.index("left_shoulder_roll_joint"): 1.0, G1_MOTORS.index("right_shoulder_roll_joint"): -1.0}
    for m, sign in swing.items():
        assert (sign * (q[:, m] - default[m])).max() > 0.3, G1_MOTORS[m]
    others = [m for m in range(len(G1_MOTORS)) if m not in swing]
    assert np.abs(q[-200:, others] - default[others]).max() < 1e-3
