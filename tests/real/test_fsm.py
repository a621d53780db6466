"""cmr-deploy's state machine (`real.runtime.fsm.step`) over random input sequences on a fake clock, in
milliseconds: no stiff state without arming on an upright, still robot; every fault reaches damping on
its tick; latched damping has no way out but the run's end; a signal ends the run after its damping."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from cmr_deploy.real.runtime.fsm import STIFF, Inputs, Machine, Mode, Timing, step

BUTTONS = ("start", "A", "B", "select")
REFUSALS = (None, None, None, "not upright: tilt 1.20 rad", "moving: left_knee_joint at 2.0 rad/s")
tick = st.fixed_dictionaries({
    "dt": st.sampled_from([0.002, 0.002, 0.002, 0.05, 0.3, 1.0]),  # s to this tick: mostly one writer period
    "fault": st.sampled_from([None] * 12 + ["stale state", "fall: tilt 1.2 rad", "loop stalled"]),
    "stop": st.sampled_from([None] * 30 + ["SIGINT received"]),
    "pressed": st.frozensets(st.sampled_from(BUTTONS), max_size=2),
    "refusal": st.sampled_from(REFUSALS),
    "done": st.sampled_from([None] * 20 + ["--duration 1 s of policy done"]),
})
timings = st.builds(Timing, arm=st.booleans(), damping_s=st.sampled_from([0.0, 0.5, 1.0]),
                    ramp_s=st.sampled_from([0.1, 2.0]), hold_s=st.sampled_from([0.0, 1.0]),
                    active=st.sampled_from([Mode.POLICY, Mode.EXCITE]), end=st.sampled_from([None, Mode.CLIP_END]),
                    end_s=st.sampled_from([0.0, 0.5, 2.0]))


def run(timing: Timing, ticks: list[dict]):
    """(inputs, machine before, step) per tick from waiting, until the run ends."""
    m, now, out = Machine(), 0.0, []
    for i, k in enumerate(ticks):
        now += k["dt"]
        x = Inputs(now, have_state=i > 0, fault=k["fault"], stop=k["stop"], pressed=k["pressed"],
                   refusal=k["refusal"], done=k["done"])
        s = step(m, x, timing)
        out.append((x, m, s))
        if s.exit:
            break
        m = s.machine
    return out


@settings(max_examples=400, deadline=None)
@given(timing=timings, ticks=st.lists(tick, min_size=1, max_size=120))
def test_no_stiff_state_without_arming_an_upright_still_robot(timing, ticks):
    for x, before, s in run(timing, ticks):
        after = s.machine.mode
        if after in STIFF and before.mode not in STIFF:  # the only way in: damping -> ramp
            assert (before.mode, after) == (Mode.DAMPING, Mode.RAMP)
            assert x.refusal is None and x.fault is None and x.stop is None and before.latched is None
            armed = before.elapsed(x.now) >= timing.damping_s if timing.arm else "start" in x.pressed
            assert armed
        if after == timing.active and before.mode != after:  # the active state only from hold
            assert before.mode == Mode.HOLD
        if after == Mode.CLIP_END and before.mode != after:  # a clip's end only from its playing, run to its end
            assert before.mode == timing.active and x.done and timing.end == Mode.CLIP_END


@settings(max_examples=400, deadline=None)
@given(timing=timings, ticks=st.lists(tick, min_size=1, max_size=120))
def test_every_fault_reaches_latched_damping_on_its_tick(timing, ticks):
    for x, before, s in run(timing, ticks):
        if s.exit or not x.have_state:
            continue
        stop = x.stop or ("select pressed" if "select" in x.pressed and not timing.arm else None)
        if x.fault or stop:
            assert s.machine.mode == Mode.DAMPING and s.machine.latched is not None
            if before.latched is None:
                assert s.machine.latched == (stop or x.fault)
        if stop or (timing.arm and s.machine.latched):  # unattended or signalled: the run ends after its damping
            assert s.machine.exit_at is not None and s.machine.exit_at <= x.now + timing.exit_damping_s


@settings(max_examples=400, deadline=None)
@given(timing=timings, ticks=st.lists(tick, min_size=1, max_size=120))
def test_no_way_out_of_latched_damping(timing, ticks):
    latched = None
    for _, before, s in run(timing, ticks):
        if before.latched is not None:
            latched = before.latched
        if latched is not None:
            assert s.machine.mode == Mode.DAMPING and s.machine.latched == latched


def test_the_unattended_sequence_in_milliseconds():
    """--arm on a still robot: damping 1 s, ramp 2 s, hold 1 s, policy until done, damping 1 s, exit."""
    t = Timing(arm=True)
    m, seen, now = Machine(), [], 0.0
    for ms in range(0, 9000, 2):
        now = ms / 1000.0
        done = "--duration 3 s of policy done" if m.mode == Mode.POLICY and m.elapsed(now) >= 3.0 else None
        s = step(m, Inputs(now, done=done), t)
        if s.why:
            seen.append((round(now, 3), s.machine.mode.value, s.why))
        if s.exit:
            seen.append((round(now, 3), "exit", s.exit))
            break
        m = s.machine
    assert seen == [(0.0, "damping", "first LowState received"), (1.0, "ramp", "--arm: damping done"),
                    (3.0, "hold", "--arm: at the default pose"), (4.0, "policy", "--arm: hold done"),
                    (7.0, "damping", "--duration 3 s of policy done"),
                    (8.0, "exit", "--duration 3 s of policy done")]
    assert m.completed


def test_a_clip_ends_held_then_damps_completed_unless_a_fault_comes_first():
    """A motion clip (--arm): policy until its last frame, clip_end for end_s, then damping latched as
    completed and the exit; a fall in clip_end latches damping there, not completed."""
    t = Timing(arm=True, end=Mode.CLIP_END, end_s=2.0, pose="the clip's first frame")

    def play(fault_at: float | None):
        m, seen = Machine(), []
        for ms in range(0, 12000, 2):
            now = ms / 1000.0
            done = "the clip's 150 frames played" if m.mode == Mode.POLICY and m.elapsed(now) >= 3.0 else None
            fault = "fall: tilt 1.2 rad" if fault_at is not None and now >= fault_at else None
            s = step(m, Inputs(now, done=done, fault=fault), t)
            seen += [(round(now, 3), s.machine.mode.value, s.why)] if s.why else []
            if s.exit:
                return seen + [(round(now, 3), "exit", s.exit)], m
            m = s.machine
        raise AssertionError("no exit")

    seen, m = play(None)
    assert seen[2:] == [(3.0, "hold", "--arm: at the clip's first frame"), (4.0, "policy", "--arm: hold done"),
                        (7.0, "clip_end", "the clip's 150 frames played"),
                        (9.0, "damping", "the clip played, its end held 2 s"),
                        (10.0, "exit", "the clip played, its end held 2 s")]
    assert m.completed
    seen, m = play(8.0)
    assert seen[-2:] == [(8.0, "damping", "fall: tilt 1.2 rad"), (9.0, "exit", "fall: tilt 1.2 rad")]
    assert not m.completed


def test_arming_waits_for_a_moving_robot_then_refuses():
    """--arm: a robot still moving gets SETTLE_S more damping (its refusal printed once), then the run is
    refused; a robot lying down is refused at once."""
    t = Timing(arm=True, damping_s=1.0, settle_s=3.0)
    m = step(Machine(), Inputs(0.0), t).machine
    notices = []
    for ms in range(2, 5000, 2):
        s = step(m, Inputs(ms / 1000.0, refusal=f"moving: left_knee_joint at {ms % 7} rad/s"), t)
        notices += [s.notice] if s.notice else []
        m = s.machine
        if m.latched:
            break
    assert notices[0].startswith("arming waits for the robot to settle") and len(notices) == 2
    assert m.latched.startswith("refusing to arm: moving") and round(m.exit_at, 3) == 5.0  # latched at 4 s
    lying = step(step(Machine(), Inputs(0.0), t).machine, Inputs(1.0, refusal="not upright: tilt 1.2 rad"), t)
    assert lying.machine.latched == "refusing to arm: not upright: tilt 1.2 rad"


def test_the_remote_moves_it_and_select_is_the_way_out():
    t = Timing(arm=False, ramp_s=0.5)
    m = step(Machine(), Inputs(0.0), t).machine
    assert step(m, Inputs(5.0), t).machine.mode == Mode.DAMPING  # nothing moves by itself
    s = step(m, Inputs(5.0, pressed=frozenset({"start"}), refusal="not upright: tilt 1.2 rad"), t)
    assert s.machine.mode == Mode.DAMPING and s.notice == "start ignored: not upright: tilt 1.2 rad"
    assert step(s.machine, Inputs(5.1, pressed=frozenset({"start"}), refusal="not upright: tilt 1.2 rad"),
                t).notice is None  # printed once
    m = step(m, Inputs(5.0, pressed=frozenset({"start"})), t).machine
    assert m.mode == Mode.RAMP
    m = step(m, Inputs(5.6), t).machine
    assert m.mode == Mode.HOLD and step(m, Inputs(60.0), t).machine.mode == Mode.HOLD  # hold waits for A
    m = step(m, Inputs(60.0, pressed=frozenset({"A"})), t).machine
    assert m.mode == Mode.POLICY
    m = step(m, Inputs(61.0, pressed=frozenset({"B"})), t).machine
    assert m.latched == "B pressed" and m.exit_at is None  # attended: damping until select
    s = step(m, Inputs(62.0, pressed=frozenset({"select"})), t)
    assert s.machine.exit_at == 63.0 and step(s.machine, Inputs(63.0), t).exit == "select pressed"
