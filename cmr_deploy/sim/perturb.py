"""The reality gap as perturbation axes of the one environment: timing, actuation, dynamics, IMU bias
and pushes, each a named value with units, neutral by default (a neutral perturbation changes nothing:
not a number of any run).

Axes (`--perturb NAME=VALUE` in cmr-sim2sim and cmr-robot-sim):
  action_latency_ms   0-150   the action reaches the motors this late (rounded to physics substeps)
  obs_delay_ms        0-150   the policy senses the state this late (rounded to policy steps)
  kp_scale, kd_scale  > 0     the servos' gains / the contract's
  effort_scale        > 0     every actuator's effort limit x this
  damping_scale, frictionloss_scale, armature_scale  >= 0   the joints' damping, friction loss, armature x this
  joint_damping       0-100   N m s/rad added to every driven joint's damping (after damping_scale)
  joint_frictionloss  0-100   N m added to every driven joint's friction loss (after frictionloss_scale);
                              the project's G1 has neither, so there these are the joints' own values
  foot_friction       > 0     sliding friction coefficient of every geom (ground and feet; MuJoCo takes the max)
  added_mass_kg       >= 0    mass added to the torso (torso_link)
  com_offset_x_m, com_offset_y_m, com_offset_z_m    the torso's centre of mass moved by this (torso frame)
  gyro_bias_rad_s     >= 0    a constant gyro bias of this magnitude, direction drawn per episode
  orientation_bias_rad >= 0   the IMU's attitude tilted by this about a horizontal axis drawn per episode
  push_mps, push_interval_s   every push_interval_s the base's planar velocity gets an impulse of
                              push_mps in a direction drawn per push (first push at a drawn phase)
  locked_hold_scale   0-10    0: the contract's locked joints welded (the teacher's model); > 0: held by
                              PD at their angle as the robot holds them (cmr-deploy's gains, core.g1's
                              HOLD_KP / HOLD_KD, x this): they swing under the walk's accelerations
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING

import numpy as np

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError

if TYPE_CHECKING:  # MuJoCo is imported where it is called: RunConfig's
    import mujoco  # readers (the commands' --help) load this module without the simulator

TORSO = "torso_link"
MAX_LATENCY_MS = 150.0


@dataclass(frozen=True)
class Perturbation:
    action_latency_ms: float = 0.0
    obs_delay_ms: float = 0.0
    kp_scale: float = 1.0
    kd_scale: float = 1.0
    effort_scale: float = 1.0
    damping_scale: float = 1.0
    frictionloss_scale: float = 1.0
    armature_scale: float = 1.0
    joint_damping: float = 0.0  # N m s/rad, added
    joint_frictionloss: float = 0.0  # N m, added
    foot_friction: float = 0.0  # 0: the model's own
    added_mass_kg: float = 0.0
    com_offset_x_m: float = 0.0
    com_offset_y_m: float = 0.0
    com_offset_z_m: float = 0.0
    gyro_bias_rad_s: float = 0.0
    orientation_bias_rad: float = 0.0
    push_mps: float = 0.0
    push_interval_s: float = 0.0
    locked_hold_scale: float = 0.0  # 0: welded

    def check(self) -> None:
        """Each axis in range, named as its option; one line each."""
        n = "--perturb "
        checks.number(n + "action_latency_ms", self.action_latency_ms, 0.0, MAX_LATENCY_MS)
        checks.number(n + "obs_delay_ms", self.obs_delay_ms, 0.0, MAX_LATENCY_MS)
        for k in ("kp_scale", "kd_scale", "effort_scale"):
            checks.number(n + k, getattr(self, k), 0.0, 10.0, lo_open=True)
        for k in ("damping_scale", "frictionloss_scale", "armature_scale"):
            checks.number(n + k, getattr(self, k), 0.0, 100.0)
        checks.number(n + "joint_damping", self.joint_damping, 0.0, 100.0)
        checks.number(n + "joint_frictionloss", self.joint_frictionloss, 0.0, 100.0)
        checks.number(n + "foot_friction", self.foot_friction, 0.0, 10.0)
        checks.number(n + "added_mass_kg", self.added_mass_kg, 0.0, 100.0)
        for k in ("com_offset_x_m", "com_offset_y_m", "com_offset_z_m"):
            checks.number(n + k, getattr(self, k), -0.5, 0.5)
        checks.number(n + "gyro_bias_rad_s", self.gyro_bias_rad_s, 0.0, 10.0)
        checks.number(n + "orientation_bias_rad", self.orientation_bias_rad, 0.0, math.pi / 4)
        checks.number(n + "push_mps", self.push_mps, 0.0, 5.0)
        checks.number(n + "push_interval_s", self.push_interval_s, 0.0, 3600.0)
        checks.number(n + "locked_hold_scale", self.locked_hold_scale, 0.0, 10.0)
        if self.push_mps > 0 and self.push_interval_s <= 0:
            raise CmrError(f"{n}push_interval_s must be > 0 with push_mps, found {self.push_interval_s:g}")

    @property
    def neutral(self) -> bool:
        return self == Perturbation()

    def changed(self) -> dict[str, float]:
        """The axes away from neutral (what a results row names)."""
        base = asdict(Perturbation())
        return {k: v for k, v in asdict(self).items() if v != base[k]}

    @classmethod
    def parse(cls, items: list[str] | tuple[str, ...]) -> Perturbation:
        """From NAME=VALUE strings; an unknown axis or a value that is not a number is one line."""
        names = [f.name for f in fields(cls)]
        kw: dict[str, float] = {}
        for item in items:
            name, eq, value = item.partition("=")
            if name not in names or not eq:
                raise CmrError(f"--perturb {item}: expected NAME=VALUE with NAME one of {', '.join(names)}")
            try:
                kw[name] = float(value)
            except ValueError:
                raise CmrError(f"--perturb {item}: {value!r} is not a number") from None
        p = cls(**kw)
        p.check()
        return p


def apply_to_model(p: Perturbation, model: mujoco.MjModel, act: np.ndarray, dofs: np.ndarray) -> None:
    """The model-level axes on a compiled model: gains, effort limits, joint dynamics, friction, mass."""
    if p.kp_scale != 1.0 or p.kd_scale != 1.0:  # tau = gain ctrl + b0 + b1 q + b2 qdot; kp in gain, b0, b1
        model.actuator_gainprm[act, 0] *= p.kp_scale
        model.actuator_biasprm[act, :2] *= p.kp_scale
        model.actuator_biasprm[act, 2] *= p.kd_scale
    if p.effort_scale != 1.0:
        model.actuator_forcerange[act] *= p.effort_scale
    model.dof_damping[dofs] = model.dof_damping[dofs] * p.damping_scale + p.joint_damping  # d' = s d + d_add
    model.dof_frictionloss[dofs] = model.dof_frictionloss[dofs] * p.frictionloss_scale + p.joint_frictionloss
    model.dof_armature[dofs] *= p.armature_scale
    if p.foot_friction > 0:
        model.geom_friction[:, 0] = p.foot_friction
    if p.added_mass_kg or p.com_offset_x_m or p.com_offset_y_m or p.com_offset_z_m:
        import mujoco

        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, TORSO)
        if b < 0:
            raise CmrError(f"robot model: no body '{TORSO}' for --perturb added_mass_kg / com_offset")
        model.body_mass[b] += p.added_mass_kg
        model.body_ipos[b] += (p.com_offset_x_m, p.com_offset_y_m, p.com_offset_z_m)


def latency_split(p: Perturbation, sim_dt: float, decimation: int) -> tuple[int, int]:
    """(q, r): with the latency L = q decimation + r substeps, a policy step applies action t - q - 1 for
    its first r substeps and action t - q for the rest."""
    substeps = int(round(p.action_latency_ms / 1000.0 / sim_dt))
    return divmod(substeps, decimation)


def episode_biases(p: Perturbation, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One episode's IMU biases: a gyro bias vector (rad/s, pelvis frame) and the attitude error as a
    rotation matrix (a tilt of orientation_bias_rad about a horizontal axis), both drawn from `rng`."""
    d = rng.normal(size=3)
    gyro = p.gyro_bias_rad_s * d / max(np.linalg.norm(d), 1e-12)
    a = rng.uniform(0.0, 2 * math.pi)
    axis = np.array([math.cos(a), math.sin(a), 0.0])
    import mujoco

    rot = np.zeros(9)
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis, p.orientation_bias_rad)
    mujoco.mju_quat2Mat(rot, quat)
    return gyro, rot.reshape(3, 3)


def sweep_levels(base: Perturbation, sweeps: list[str] | tuple[str, ...]) -> list[Perturbation]:
    """`base` itself (the reference every level is compared with), then `base` at every level of each
    `AXIS=v1,v2,...` (one axis varied at a time, the others at base): the levels an envelope plots.
    One line for an unknown axis, a bad value, or an axis swept twice."""
    import dataclasses

    out, seen = [base], set()
    for s in sweeps:
        name, eq, values = s.partition("=")
        if name in seen:
            raise CmrError(f"--sweep {s}: {name} is swept twice")
        seen.add(name)
        levels = [v for v in values.split(",") if v.strip()]
        if not eq or not levels:
            names = ", ".join(f.name for f in fields(Perturbation))
            raise CmrError(f"--sweep {s}: expected AXIS=v1,v2,... with AXIS one of {names}")
        for v in levels:
            one = Perturbation.parse([f"{name}={v}"])  # names and checks the axis and the value
            p = dataclasses.replace(base, **{name: getattr(one, name)})
            p.check()
            if p not in out:
                out.append(p)
    return out
