"""The excitation run for a G1 hanging on its gantry (feet free): what `cmr-deploy --excite` sends in place
of a policy, and what `cmr-identify` fits the robot's reality gap from.

Per joint group (left leg, right leg, waist, arms), one after the other while the other groups hold the
stand pose, four segments around the stand pose:
  steps      offsets +A, 0, -A, 0 (smooth 0.15 s transitions, 0.75 s each): the settled error under
             gravity's known torque gives the delivered kp apart from armature; approaching a pose
             from both sides shows the friction loss's dead band
  sine       a multisine (4 frequencies 0.6-3.7 Hz, distinct per joint) at the commanded gains:
             latency, armature and the total velocity gain
  sine_kd    the same at kd x KD_LOW: the kd scale and the joints' damping both multiply dq at one
             commanded kd, two commanded kd tell them apart
  sine_kp    the same at kp x KP_LOW: kp's scale again, against the inertia (armature)
A rest of REST_S at the start (every joint held still) gives the IMU's attitude and gyro bias.

Bounds, per joint: the offset's amplitude A is at most the group's AMPLITUDE (rad), at most
TORQUE_FRACTION of the joint's effort limit / kp (so the PD torque a full offset asks stays inside the
motor), and the targets stay inside the joint's range less the runtime's margin; the multisine's peak
target velocity is at most MAX_VELOCITY (rad/s). The frames still pass the runtime's safety layer.
Gains are the stand's hold gains (`core.g1`), never above them (the safety layer's kp/kd bounds hold).
Units: rad, rad/s, N m/rad, N m s/rad, s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS, HOLD_KD, HOLD_KP, stand_pose
from cmr_deploy.core.robot_limits import JointLimits

TICK = 0.002  # s: one frame (the runtime's writer period)
GROUPS: dict[str, tuple[str, ...]] = {
    "left_leg": G1_MOTORS[0:6],
    "right_leg": G1_MOTORS[6:12],
    "waist": G1_MOTORS[12:15],
    "arms": G1_MOTORS[15:29],
}
AMPLITUDE = {"left_leg": 0.15, "right_leg": 0.15, "waist": 0.08, "arms": 0.2}  # rad
FREQS = np.array([0.6, 1.3, 2.3, 3.7])  # Hz: the multisine's components (x (1 + 0.05 j) for joint j)
SEGMENTS = (("steps", 3.0), ("sine", 4.0), ("sine_kd", 3.0), ("sine_kp", 3.0))  # (name, s)
REST_S = 2.0
KD_LOW, KP_LOW = 0.4, 0.6  # the commanded gains' factors in sine_kd and sine_kp
TORQUE_FRACTION = 0.5
MAX_VELOCITY = 3.0  # rad/s
EDGE_S = 0.4  # s: the multisine fades in and out over this


@dataclass(frozen=True)
class Segment:
    group: str  # "" for the rest
    name: str
    start: float  # s from the excitation's start
    stop: float


@dataclass
class Excitation:
    """The whole schedule at TICK: q, kp, kd per frame and motor (motor order), and its segments."""

    q: np.ndarray  # (frames, 29) rad
    kp: np.ndarray  # (frames, 29)
    kd: np.ndarray  # (frames, 29)
    segments: list[Segment]
    segment: np.ndarray  # (frames,) the index of the segment each frame is in

    @property
    def duration(self) -> float:
        return self.q.shape[0] * TICK


def _smooth_step(x: np.ndarray) -> np.ndarray:
    """0 -> 1 with zero slope at both ends (a raised cosine), for x in [0, 1]."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(x, 0.0, 1.0))


def build(stand: np.ndarray, kp: np.ndarray, kd: np.ndarray, effort: np.ndarray, q_lo: np.ndarray,
          q_hi: np.ndarray, groups: tuple[str, ...] = tuple(GROUPS)) -> Excitation:
    """The schedule around `stand` with the hold gains kp, kd, per motor; effort (N m) and the safe range
    [q_lo, q_hi] bound the amplitudes. One line for an unknown group or a stand pose outside the range."""
    unknown = [g for g in groups if g not in GROUPS]
    if unknown or not groups:
        raise CmrError(f"--excite: unknown group '{unknown[0] if unknown else ''}' (known: {', '.join(GROUPS)})")
    if np.any(stand < q_lo) or np.any(stand > q_hi):
        j = int(np.argmax((stand < q_lo) | (stand > q_hi)))
        raise CmrError(f"excitation: the stand pose of {G1_MOTORS[j]} is outside its safe range")
    index = {n: i for i, n in enumerate(G1_MOTORS)}
    n_rest = int(round(REST_S / TICK))
    qs, kps, kds = [np.tile(stand, (n_rest, 1))], [np.tile(kp, (n_rest, 1))], [np.tile(kd, (n_rest, 1))]
    segments, t = [Segment("", "rest", 0.0, REST_S)], REST_S
    for g in groups:
        m = np.array([index[j] for j in GROUPS[g]])
        room = np.minimum(stand[m] - q_lo[m], q_hi[m] - stand[m])  # rad to the nearer edge of the range
        amp = np.minimum.reduce([np.full(m.size, AMPLITUDE[g]), TORQUE_FRACTION * effort[m] / kp[m], room])
        f = FREQS[None, :] * (1.0 + 0.05 * np.arange(m.size))[:, None]  # (joints, components) Hz
        phase = np.pi * np.arange(FREQS.size)[None, :] ** 2 / FREQS.size + 0.9 * np.arange(m.size)[:, None]
        amp = np.minimum(amp, MAX_VELOCITY / (2 * np.pi * f.mean(axis=1)))  # peak velocity <= MAX_VELOCITY
        for name, dur in SEGMENTS:
            n = int(round(dur / TICK))
            tt = np.arange(n) * TICK
            if name == "steps":
                quarter = dur / 4
                levels = np.array([1.0, 0.0, -1.0, 0.0])
                k = np.minimum((tt // quarter).astype(int), 3)
                prev = np.where(k > 0, levels[np.maximum(k - 1, 0)], 0.0)
                x = _smooth_step((tt - k * quarter) / 0.15)
                off = (prev + (levels[k] - prev) * x)[:, None] * amp[None, :] * np.where(np.arange(m.size) % 2, -1, 1)
            else:  # sum of sines / number of components, faded in and out
                w = _smooth_step(tt / EDGE_S) * _smooth_step((dur - tt) / EDGE_S)
                s = np.sin(2 * np.pi * f[None, :, :] * tt[:, None, None] + phase[None]).sum(axis=2) / FREQS.size
                off = w[:, None] * s * amp[None, :]
            q = np.tile(stand, (n, 1))
            q[:, m] = np.clip(stand[m] + off, q_lo[m], q_hi[m])
            gp, gd = np.tile(kp, (n, 1)), np.tile(kd, (n, 1))
            if name == "sine_kd":
                gd[:, m] *= KD_LOW
            if name == "sine_kp":
                gp[:, m] *= KP_LOW
            qs.append(q)
            kps.append(gp)
            kds.append(gd)
            segments.append(Segment(g, name, t, t + dur))
            t += dur
    index_of = np.concatenate([np.full(len(x), i) for i, x in enumerate(qs)])  # one block per segment, in order
    return Excitation(np.concatenate(qs), np.concatenate(kps), np.concatenate(kds), segments, index_of)


def for_limits(joints: JointLimits, q_lo: np.ndarray, q_hi: np.ndarray,
               groups: tuple[str, ...] = tuple(GROUPS)) -> Excitation:
    """The schedule for a robot: around the stand pose (`core.g1`) at the hold gains, each joint's effort
    limit from the robot's limits, targets inside [q_lo, q_hi] (the safety layer's ranges)."""
    return build(np.array(stand_pose()), np.array(HOLD_KP), np.array(HOLD_KD), joints.effort, q_lo, q_hi, groups)


def for_model(model, q_lo: np.ndarray, q_hi: np.ndarray, groups: tuple[str, ...] = tuple(GROUPS)) -> Excitation:
    """As for_limits, the effort limits from a compiled MuJoCo model."""
    return for_limits(JointLimits.from_model(model), q_lo, q_hi, groups)
