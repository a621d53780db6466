"""The robot's own reality gap from an excitation log (`cmr-deploy --excite`): the logged LowCmd frames
replayed on the emulator's G1 (`real.emulator.robot`: the one environment, the motors' law `motor_law`), the
pelvis welded where the stand holds it, and fitted by joint group to the logged joint angles.

Per group (`real.runtime.excite.GROUPS`), six values, each the `--perturb` axis it stands for:
  action_latency_ms   LowCmd sent -> the motion it causes, seen in LowState as received (ms): the wire
                      both ways and the motors' own delay; a policy's compute time comes on top
  kp_scale, kd_scale  the gains the motors deliver / the commanded
  joint_damping       N m s/rad added to each joint of the group
  joint_frictionloss  N m added to each joint of the group
  armature_scale      the joints' armature x this
Least squares over the replayed angles (`mujoco.sysid.optimize`, scipy's trust-region backend), started
from the motors' law fitted to their torque estimate (or a latency grid where that does not follow the
law), the groups in FIT_ORDER, each replayed with the groups fitted before it; 95 % intervals from its
Jacobian (`mujoco.sysid.calculate_intervals`) widened by sqrt(n / n_eff) for the residual's correlation
in time (n_eff = n (1 - rho) / (1 + rho), rho its lag-one autocorrelation: neighbouring samples are not
independent errors), and by the model error TOLERANCE in `combine`. At rest (the run's first
REST_S, every joint held), the IMU's attitude bias (the tilt of its gravity from the pelvis's vertical:
the stand must hold the pelvis level; the fit cannot tell a tilted stand from a biased IMU) and gyro bias.

Why not sysid's own rollout: the motors' law is a PD whose commanded gains change from segment to
segment (how kd's scale is told from the joints' damping), and the latency delays its targets; sysid's
rollout drives a model's actuators with a control signal, which does not express either. Its
parameters, optimizer and intervals are used as they are.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from mujoco import rollout

from cmr_deploy.core.errors import CmrError, one_line
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.policy.observation import tilt
from cmr_deploy.real.log.logread import RunLogData
from cmr_deploy.real.runtime.excite import GROUPS, SEGMENTS, TICK

AXES = ("action_latency_ms", "kp_scale", "kd_scale", "joint_damping", "joint_frictionloss", "armature_scale")
NEUTRAL = np.array([0.0, 1.0, 1.0, 0.0, 0.0, 1.0])
LOWER = np.array([0.0, 0.2, 0.05, 0.0, 0.0, 0.05])
UPPER = np.array([150.0, 5.0, 10.0, 20.0, 10.0, 20.0])
SUB = 5  # residual every SUB physics steps (10 ms)
SKIP_S = 0.2  # s at a window's start left out of the residual (the replay starting from a measured state)
LATENCY_GRID = np.arange(0.0, 124.0, 8.0)  # ms (the fit refines it)
UNEXPLAINED = 0.005  # rad: a joint whose residual after the fit is larger is not explained by the fitted values
# The model error of the fit, per axis: the largest recovery error over tools/bench/bench_identify.py's draws on
# the emulator (known perturbations, the same G1 model), rounded up. The intervals add it to the fit's own.
# Measured (seeds 0-9, results/bench_identify.json): latency 2.5 ms (the emulator applies a command at the
# first 2 ms physics step past its latency, one tick of the log's resolution, and the state reaches the
# log 0.5 ms after its step), kp 0.001, kd 0.009, damping 0.007, friction loss 0.004, armature 0.073,
# attitude 1e-5 rad; rounded up with room for the loopback wire's jitter (the DDS test).
TOLERANCE = {"action_latency_ms": 3.0, "kp_scale": 0.01, "kd_scale": 0.02, "joint_damping": 0.02,
             "joint_frictionloss": 0.01, "armature_scale": 0.1, "orientation_bias_rad": 0.002,
             "gyro_bias_rad_s": 0.002}


@dataclass
class GroupSpan:
    group: str
    segments: list[tuple[str, float, float]]  # (name, start, stop) s, log clock


def spans(log: RunLogData) -> tuple[tuple[float, float], list[GroupSpan]]:
    """The rest and each group's segments, from the excitation's events; one line when the log holds no
    excitation (or was cut inside it)."""
    ev = log.segments("excite")
    where = f"log {log.path.name}"
    if not ev:
        walking = any(e.get("kind") == "state" and e.get("state") == "policy" for e in log.events)
        if walking:
            raise CmrError(
                f"{where}: a policy run, not an excitation: a walking log's floating base and contacts make a "
                "whole-body replay chaotic; run cmr-deploy --excite on the stand and identify that"
            )
        raise CmrError(f"{where}: no excitation in it (no 'excite' events; record one with cmr-deploy --excite)")
    after = [e["t_ns"] / 1e9 for e in log.events if e.get("kind") == "state" and e["t_ns"] / 1e9 > ev[-1]["t"]]
    end = min(after) if after else float(log.states.t[-1])
    bounds = [e["t"] for e in ev] + [end]
    rest, blocks = None, {}
    for i, e in enumerate(ev):
        if e.get("group") == "":
            rest = (bounds[i], bounds[i + 1])
        else:
            blocks.setdefault(e.get("group"), []).append((e.get("segment"), bounds[i], bounds[i + 1]))
    names = [n for n, _ in SEGMENTS]
    if rest is None or not blocks or any([x[0] for x in b] != names for b in blocks.values()):
        raise CmrError(f"{where}: the excitation is incomplete (its rest or a group's {', '.join(names)} is missing)")
    unknown = [g for g in blocks if g not in GROUPS]
    if unknown:
        raise CmrError(f"{where}: excitation group '{unknown[0]}' is not one of {', '.join(GROUPS)}")
    short = min(b - a - d for (_, a, b), (_, d) in zip([x for v in blocks.values() for x in v],
                                                        [x for _ in blocks for x in SEGMENTS]))
    if short < -0.05 or log.states.t[-1] < end - 0.1:
        raise CmrError(f"{where}: the excitation was cut short (a segment ran {-short:.2f} s less than designed)")
    return rest, [GroupSpan(g, blocks[g]) for g in FIT_ORDER if g in blocks]


def check_position_targets(log: RunLogData) -> None:
    """The motors' law fitted here takes position targets with kp and kd (what cmr-deploy sends): a log whose
    commands carry velocity targets or feed-forward torque is refused in one line."""
    c = log.cmds
    if np.any(c["dq"] != 0) or np.any(c["tau"] != 0):
        raise CmrError(f"log {log.path.name}: LowCmd frames carry velocity targets or feed-forward torque; the "
                       "fit models position targets with kp and kd (what cmr-deploy sends)")


class FixedBaseReplay:
    """The logged commands replayed on a fixed-base G1: the robot file prepared as every environment
    prepares it (`sim.mjcf.prepare_spec`: armature and effort limits where the file has none, a joint
    actuator per motor), its floating base removed (held where the stand holds it), each motor's
    actuator the motors' law at one segment's commanded gains, rolled out by MuJoCo's rollout module
    (every segment and finite-difference column in one threaded call)."""

    def __init__(self, log: RunLogData, robot: Path | None = None, threads: int = 2):
        from cmr_deploy.real.emulator.robot import motor_contract
        from cmr_deploy.sim.mjcf import DEFAULT_ROBOT, load_spec, prepare_spec

        path = Path(robot) if robot else DEFAULT_ROBOT
        spec = load_spec(path)
        prepare_spec(spec, motor_contract(), str(path))
        for j in [j for j in spec.joints if j.type == mujoco.mjtJoint.mjJNT_FREE]:
            spec.delete(j)  # the pelvis fixed to the world: the stand
        try:
            m = self.model = spec.compile()
        except Exception as e:
            raise CmrError(f"robot file {path}: does not compile without its floating base ({one_line(e)})") from None
        jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in G1_MOTORS]
        self.qadr, self.dadr = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
        self.act = np.array([int(np.flatnonzero((m.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
                                                & (m.actuator_trnid[:, 0] == j))[0]) for j in jid])
        m.actuator_gaintype[self.act] = mujoco.mjtGain.mjGAIN_FIXED
        m.actuator_biastype[self.act] = mujoco.mjtBias.mjBIAS_AFFINE
        m.actuator_ctrllimited[self.act] = 0
        # the motors' stiffness from the state at each step's start, their damping implicit (implicitfast), as the
        # emulator's motor_law: a driver closes its PD far faster than the 2 ms steps, which an explicit kd is not
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        self.base = (m.dof_damping[self.dadr].copy(), m.dof_frictionloss[self.dadr].copy(),
                     m.dof_armature[self.dadr].copy())
        self.datas = [mujoco.MjData(m) for _ in range(max(1, threads))]
        check_position_targets(log)
        s, c = log.states, log.cmds  # the states timed by their ticks
        self.ts, self.q_meas, self.dq_meas, self.tau_meas = s.tick_t, s["q"], s["dq"], s["tau"]
        self.tc, self.cq, self.ckp, self.ckd = c.t, c["q"], c["kp"], c["kd"]
        self.log = log
        self._state_spec = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def measured(self, t: np.ndarray, key: str = "q") -> np.ndarray:
        """The logged q (or tau_est: key "tau") at times t, linear between frames, per motor."""
        src = self.q_meas if key == "q" else self.tau_meas
        return np.stack([np.interp(t, self.ts, src[:, j]) for j in range(len(G1_MOTORS))], axis=1)

    def gains(self, t0: float, t1: float, where: str) -> tuple[np.ndarray, np.ndarray]:
        """The commanded kp, kd per motor over [t0, t1): one value each (a segment holds its gains)."""
        sel = (self.tc >= t0) & (self.tc < t1)
        kp, kd = self.ckp[sel], self.ckd[sel]
        if sel.sum() == 0 or np.ptp(kp, axis=0).max() > 1e-3 or np.ptp(kd, axis=0).max() > 1e-3:
            raise CmrError(f"{where}: the commanded gains change inside an excitation segment (or none were sent)")
        return kp[0], kd[0]

    def rollout(self, segs: list[tuple[float, float, np.ndarray, np.ndarray]], values: list[np.ndarray]
                ) -> list[list[np.ndarray]]:
        """q (steps, 29) after each physics step, per value set (29 motors x AXES) and segment
        (t0, t1, kp, kd): the replay from the measured state at t0, targets delayed by each motor's latency
        (linear between frames)."""
        m = self.model
        models, states, ctrls, n_max = [], [], [], max(int(round((b - a) / TICK)) for a, b, _, _ in segs)
        d = self.datas[0]
        first = []  # each segment's initial state: the measured q, dq at its start (the same for every value set)
        for t0, _, _, _ in segs:
            mujoco.mj_resetData(m, d)
            d.qpos[self.qadr] = [np.interp(t0, self.ts, self.q_meas[:, j]) for j in range(len(G1_MOTORS))]
            d.qvel[self.dadr] = [np.interp(t0, self.ts, self.dq_meas[:, j]) for j in range(len(G1_MOTORS))]
            st = np.empty(mujoco.mj_stateSize(m, self._state_spec))
            mujoco.mj_getState(m, d, st, self._state_spec)
            first.append(st)
        b_damp, b_fric, b_arm = self.base
        for v in values:
            for (t0, _, kp, kd), st in zip(segs, first, strict=True):
                mm = copy.copy(m)
                mm.dof_damping[self.dadr] = b_damp + v[:, 3]  # d' = d + d_add
                mm.dof_frictionloss[self.dadr] = b_fric + v[:, 4]
                mm.dof_armature[self.dadr] = b_arm * v[:, 5]
                # tau = s_p kp (q_cmd - q) - s_d kd dq: gain s_p kp, bias (0, -s_p kp, -s_d kd)
                mm.actuator_gainprm[self.act, 0] = v[:, 1] * kp
                mm.actuator_biasprm[self.act, :3] = np.stack([0 * kp, -v[:, 1] * kp, -v[:, 2] * kd], axis=1)
                models.append(mm)
                t = t0 + TICK * np.arange(n_max)
                ctrl = np.zeros((n_max, m.nu))
                for j in range(len(G1_MOTORS)):
                    ctrl[:, self.act[j]] = np.interp(t - v[j, 0] / 1000.0, self.tc, self.cq[:, j])
                ctrls.append(ctrl)
                states.append(st)
        out, _ = rollout.rollout(models, self.datas, np.array(states), np.array(ctrls))
        q = out[:, :, 1 + self.qadr]  # FULLPHYSICS: time, then qpos
        k, res = 0, []
        for _ in values:
            row = []
            for t0, t1, _, _ in segs:
                row.append(q[k, : int(round((t1 - t0) / TICK))])
                k += 1
            res.append(row)
        return res


def per_motor(fitted: dict[str, np.ndarray]) -> np.ndarray:
    """(29, AXES) values: each group's fitted values on its motors, neutral elsewhere."""
    v = np.tile(NEUTRAL, (len(G1_MOTORS), 1))
    index = {n: i for i, n in enumerate(G1_MOTORS)}
    for g, x in fitted.items():
        v[[index[j] for j in GROUPS[g]]] = x
    return v


def _n_eff_factor(r: np.ndarray) -> float:
    """sqrt(n / n_eff) for residuals r (lag-one autocorrelation rho: n_eff = n (1 - rho) / (1 + rho))."""
    r = r - r.mean()
    rho = float(np.dot(r[:-1], r[1:]) / max(np.dot(r, r), 1e-300)) if r.size > 2 else 0.0
    rho = min(max(rho, 0.0), 0.999)
    return math.sqrt((1 + rho) / (1 - rho))


STEP = np.array([10.0, 0.1, 0.1, 0.5, 0.2, 0.2])  # the optimizer's unit per axis: value = NEUTRAL + STEP u


FIT_ORDER = ("left_leg", "right_leg", "arms", "waist")  # the waist carries the arms: fitted after them


def fit_group(replay: FixedBaseReplay, w: GroupSpan, where: str = "log", others: dict | None = None) -> dict:
    """One group's six values with their intervals, and its residual per joint before and after (rad); the
    groups fitted before it (`others`) replayed with their values (the waist's motion swings the arms)."""
    from mujoco import sysid

    others = dict(others or {})
    if not hasattr(sysid, "optimize"):  # its __init__ drops the names when the extra's packages are missing
        raise CmrError("cmr-identify needs MuJoCo's sysid extra: pip install -e '.[robot]' (mujoco[sysid])")
    from absl import logging as absl_logging

    absl_logging.set_verbosity(absl_logging.ERROR)  # sysid's notes on starting points: the fit reports its own
    index = {n: i for i, n in enumerate(G1_MOTORS)}
    motors = np.array([index[j] for j in GROUPS[w.group]])
    segs = [(a, b, *replay.gains(a, b, where)) for _, a, b in w.segments]
    keeps, targets = [], []
    for a, b, _, _ in segs:
        k = np.arange(int(SKIP_S / TICK), int(round((b - a) / TICK)), SUB)
        keeps.append(k)
        targets.append(replay.measured(a + TICK * (k + 1))[:, motors])
    scale = np.maximum(np.concatenate(targets).std(axis=0), 0.01)  # rad: each joint's motion counts alike
    rms = lambda r: np.sqrt(np.mean((r.reshape(-1, motors.size) * scale) ** 2, axis=0))  # noqa: E731 - rad per joint

    def residuals(xs: list[np.ndarray], sel: list[int]) -> np.ndarray:
        """(m, len(xs)): the scaled angle errors over the segments `sel` for each value set xs."""
        qs = replay.rollout([segs[i] for i in sel], [per_motor({**others, w.group: x}) for x in xs])
        return np.stack([np.concatenate([((q[i][keeps[s]][:, motors] - targets[s]) / scale).ravel()
                                         for i, s in enumerate(sel)]) for q in qs], axis=1)

    lo, hi = (LOWER - NEUTRAL) / STEP, (UPPER - NEUTRAL) / STEP
    everything = list(range(len(segs)))

    def fn(u, _params):
        u = np.asarray(u, float)
        cols = u.reshape(len(AXES), -1).T  # one value set per column (the finite-difference batch)
        r = residuals([NEUTRAL + STEP * c for c in cols], everything)
        return [r if u.ndim == 2 else r[:, 0]], None, None

    def solve(x0: np.ndarray):
        params = sysid.ParameterDict()
        u0 = np.clip((x0 - NEUTRAL) / STEP, lo, hi)
        for i, name in enumerate(AXES):
            params.add(sysid.Parameter(name, u0[i], lo[i], hi[i]))
        params.move_off_bounds(fraction=0.005, at_bound_tol=0.002)  # damping 0.1, friction loss 0.05 from 0
        with contextlib.redirect_stdout(io.StringIO()):  # its scipy backend prints every iteration
            _, res = sysid.optimize(params, fn, optimizer="scipy", verbose=False, max_iters=80, diff_step=1e-3,
                                    x_scale="jac")
        u = np.asarray(res.x, float).ravel()
        r = fn(u, None)[0][0]
        return NEUTRAL + STEP * u, res, r

    def grid_start() -> np.ndarray:
        """The latency on the multisine at the commanded gains, the others neutral."""
        grid = residuals([np.r_[L, NEUTRAL[1:]] for L in LATENCY_GRID], [1])
        return np.r_[LATENCY_GRID[int(np.argmin((grid**2).sum(axis=0)))], NEUTRAL[1:]]

    # Two starts: the motors' law fitted to their torque estimate (latency, kp and kd scales: linear, cheap;
    # good where tau_est is the delivered torque), and a latency grid with the others neutral. The first
    # that explains every joint (residual < UNEXPLAINED) is kept; else the better of both. The residual
    # has local minima in the latency where kp, kd and armature are far from neutral.
    st = replay.ts
    sel = (st >= w.segments[0][1]) & (st < w.segments[-1][2])
    sse, L_tau, g_tau, _, _ = torque_fit(replay.log, sel, list(motors))
    y2 = float(np.sum(replay.tau_meas[sel][:, motors] ** 2))
    starts = [("torque", lambda: np.r_[L_tau, np.clip(g_tau, LOWER[1:3], UPPER[1:3]), NEUTRAL[3:]]),
              ("grid", grid_start)]
    if sse > 0.05 * y2:  # the torque estimate does not follow the motors' law: the grid first
        starts.reverse()
    best = None
    for name, start in starts:
        x0 = start()
        x, res, r = solve(x0)
        if best is None or r @ r < best[2] @ best[2]:
            best = (x, res, r, name, x0)
        if rms(r).max() < UNEXPLAINED:
            break
    x, res, after, start_name, x0 = best
    before = residuals([NEUTRAL.copy()], everything)[:, 0]
    _, half = sysid.calculate_intervals([after], np.asarray(res.jac))
    half = np.asarray(half, float) * STEP * _n_eff_factor(after)
    return _group_result(w.group, x, half, rms(before), rms(after), start_name, x0)


def _group_result(group: str, x, half, before, after, start_name: str, x0) -> dict:
    """A group's fit as identified.json writes it: each value with its 95 % interval (clipped to the axis'
    bounds) and standard error; the residual per joint (rad) before and after; the start it came from."""
    return {
        "group": group,
        "values": {
            a: {
                "value": float(x[i]),
                "low": float(max(x[i] - half[i], LOWER[i])),
                "high": float(min(x[i] + half[i], UPPER[i])),
                "se": float(half[i] / 1.96),
            }
            for i, a in enumerate(AXES)
        },
        "residual_before": dict(zip(GROUPS[group], before.tolist(), strict=True)),
        "residual_after": dict(zip(GROUPS[group], after.tolist(), strict=True)),
        "start": {"from": start_name, "values": x0.tolist()},
    }


def imu_bias(log: RunLogData, rest: tuple[float, float]) -> dict:
    """At rest: the IMU's attitude tilt from the pelvis's vertical (rad) and its gyro bias magnitude (rad/s),
    each with a 95 % interval (1.96 se of the rest's frames, widened for their correlation)."""
    from cmr_deploy.real.runtime.state import gravity_of

    s = log.states
    sel = (s.t >= rest[0] + 0.2) & (s.t <= rest[1])
    if sel.sum() < 50:
        raise CmrError(f"log {log.path.name}: the excitation's rest holds {int(sel.sum())} LowState frames (< 50)")
    g = np.array([gravity_of(q) for q in s["quat"][sel]])
    tilts = tilt(g)  # rad between the IMU's z and up, frame by frame
    gyro = s["gyro"][sel]
    gm = gyro.mean(axis=0)

    def entry(v: float, samples: np.ndarray, axis: str) -> dict:
        se = samples.std(ddof=1) / math.sqrt(samples.size) * _n_eff_factor(samples)
        half = 1.96 * se + TOLERANCE[axis]
        return {"value": float(v), "low": float(max(v - half, 0.0)), "high": float(v + half)}

    tilt_mean = tilt(g.mean(axis=0) / np.linalg.norm(g.mean(axis=0)))
    return {"orientation_bias_rad": entry(tilt_mean, tilts, "orientation_bias_rad"),
            "gyro_bias_rad_s": entry(float(np.linalg.norm(gm)), gyro @ (gm / max(np.linalg.norm(gm), 1e-12)),
                                     "gyro_bias_rad_s")}


def combine(groups: list[dict], axes: tuple[str, ...] = AXES, tolerance: dict | None = None) -> dict[str, dict]:
    """One value per axis from the groups': their inverse-variance weighted mean v = sum(w_i v_i) / sum(w_i),
    w_i = 1 / se_i^2, its se 1 / sqrt(sum w_i) times the Birge ratio sqrt(chi2 / (k - 1)) where the groups
    disagree beyond their own errors (chi2 = sum w_i (v_i - v)^2 > k - 1); the interval 1.96 se, widened by
    the axis's TOLERANCE (the model error the emulator benchmark measured); the group-wise values beside."""
    out = {}
    for a in axes:
        vals = [g["values"][a] for g in groups]
        v = np.array([x["value"] for x in vals])
        i = AXES.index(a) if a in AXES else None
        wide = float(UPPER[i] - LOWER[i]) if i is not None else 1.0  # no interval from the fit: the whole range
        se = np.array([min(max(x["se"], 1e-9), wide) if math.isfinite(x["se"]) else wide for x in vals])
        w = 1.0 / se**2
        mean = float(np.sum(w * v) / np.sum(w))
        chi2 = float(np.sum(w * (v - mean) ** 2))
        se_m = float(
            1.0 / np.sqrt(np.sum(w)) * (math.sqrt(chi2 / (v.size - 1)) if v.size > 1 and chi2 > v.size - 1 else 1.0)
        )
        half = 1.96 * se_m + (tolerance or TOLERANCE)[a]
        out[a] = {"value": mean, "low": max(mean - half, float(LOWER[i])), "high": min(mean + half, float(UPPER[i])),
                  "groups": {g["group"]: g["values"][a] for g in groups}}
    return out


WALK_LATENCY_GRID = np.arange(0.0, 122.0, 2.0)  # ms
# From a walking log the latency is coarser: the grid's 2 ms, a policy's targets held 20 ms and stepping
# between two 2 ms frames (read linearly between them: 1 ms), the emulator's 2 ms physics step: 5 ms.
WALK_TOLERANCE = {**TOLERANCE, "action_latency_ms": 5.0}
WALK_AXES = ("action_latency_ms", "kp_scale", "kd_scale")
NOT_FROM_WALKING = ("joint_damping", "joint_frictionloss", "armature_scale", "orientation_bias_rad", "gyro_bias_rad_s")


def torque_fit(log: RunLogData, sel: np.ndarray, mot: list[int]) -> tuple:
    """(sse, L ms, (s_p, s_d), design, residual): the motors' law fitted to the torque estimate over the
    LowState frames `sel` of motors `mot`, tau_est = s_p kp (q_cmd(t - L) - q) - s_d kd dq, linear least
    squares at each L of WALK_LATENCY_GRID, the L of the least squared error."""
    s, c = log.states, log.cmds
    # each torque against the state of the frame before it (a motor's PD acts on the state it last read,
    # a LowState reports the state after the step that torque drove): only where that frame is the tick
    # just before (the runtime keeps the newest LowState, so a busy one skips some)
    steps = np.diff(s["tick"].astype(np.int64)) % 2**32
    i = np.flatnonzero(sel)
    i = i[i > 0]
    i = i[steps[i - 1] == np.median(steps)]
    t, q, dq, tau = s.tick_t[i], s["q"][i - 1], s["dq"][i - 1], s["tau"][i]
    best = None
    for L in WALK_LATENCY_GRID:
        ts = t - L / 1000.0
        k = np.clip(np.searchsorted(c.t, ts, side="right") - 1, 0, c.t.size - 1)
        qc = np.stack([np.interp(ts, c.t, c["q"][:, j]) for j in mot], axis=1)
        a = np.stack([(c["kp"][k][:, mot] * (qc - q[:, mot])).ravel(),
                      (-c["kd"][k][:, mot] * dq[:, mot]).ravel()], axis=1)
        y = tau[:, mot].ravel()
        x, *_ = np.linalg.lstsq(a, y, rcond=None)
        r = y - a @ x
        if best is None or r @ r < best[0]:
            best = (float(r @ r), float(L), x, a, r)
    return best


def fit_walking(log: RunLogData) -> dict:
    """From a policy run: per group, the latency and the delivered gains from the motors' torque estimate,
    joint by joint with the measured q, dq as inputs (no replay): tau_est = s_p kp (q_cmd(t - L) - q) -
    s_d kd dq, linear in (s_p, s_d) at each L of a grid, the L of the least squared error. Valid where
    tau_est is the torque the motor delivers (the emulator's is; a real G1's is estimated from its
    current). Damping, friction loss and armature need the joints' accelerations through the whole
    body's contacts, the IMU's bias a robot at rest: not from a walking log."""
    where = f"log {log.path.name}"
    starts = [e["t_ns"] / 1e9 for e in log.events if e.get("kind") == "state" and e.get("state") == "policy"]
    if not starts:
        raise CmrError(f"{where}: no policy state in it (neither an excitation nor a walking run)")
    ends = [e["t_ns"] / 1e9 for e in log.events if e.get("kind") == "state" and e["t_ns"] / 1e9 > starts[0]
            and e.get("previous") == "policy"]
    t0, t1 = starts[0] + 0.5, (min(ends) if ends else float(log.states.t[-1]))
    s = log.states
    sel = (s.t >= t0) & (s.t <= t1)
    if sel.sum() < 250:
        raise CmrError(f"{where}: {int(sel.sum())} LowState frames in the policy state (< 250: 0.5 s)")
    check_position_targets(log)
    index = {n: i for i, n in enumerate(G1_MOTORS)}
    out = {}
    for g, joints in GROUPS.items():
        sse, L, x, a, r = torque_fit(log, sel, [index[j] for j in joints])
        cov = sse / max(r.size - 2, 1) * np.linalg.inv(a.T @ a) * _n_eff_factor(r) ** 2
        se = np.sqrt(np.diag(cov))
        vals = {"action_latency_ms": (L, WALK_LATENCY_GRID[1] - WALK_LATENCY_GRID[0]), "kp_scale": (x[0], 1.96 * se[0]),
                "kd_scale": (x[1], 1.96 * se[1])}
        out[g] = {"group": g, "torque_residual_nm": float(np.sqrt(sse / r.size)),
                  "values": {a_: {"value": float(v), "low": float(v - h - WALK_TOLERANCE[a_]),
                                  "high": float(v + h + WALK_TOLERANCE[a_]), "se": float(h / 1.96)}
                             for a_, (v, h) in vals.items()}}
    return out
