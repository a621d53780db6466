"""unitree_rl_gym's G1 deploy configs (`deploy/deploy_mujoco/configs/g1.yaml` and
`deploy/deploy_real/configs/g1.yaml`) as a contract, with the observation its deploy scripts build.

The config holds gains, defaults, scales and sizes; the layout is the family's deploy script's (47
values for the G1): ang_vel * ang_vel_scale, projected gravity, command * cmd_scale, (q - default) *
dof_pos_scale, qdot * dof_vel_scale, the last action, sin and cos of a gait phase of period 0.8 s
(the scripts' constant) running from 0; target = default + action_scale * action.
- deploy_mujoco (`simulation_dt`, `control_decimation`): the 12 leg joints in motor order; the family's
  12-DOF model has no upper-body joints, so the other 17 are locked at 0 rad (welded).
- deploy_real (`control_dt`, `leg_joint2motor_idx`): the legs bound through their motor indices; the
  waist and arms held by PD at `arm_waist_target` with `arm_waist_kps` / `arm_waist_kds`, as the
  real robot holds them; commands clamped to +-`max_cmd` (the sticks times max_cmd).
"""

from __future__ import annotations

from typing import Any

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks.built import Built, numbers, refuse_unknown, require
from cmr_deploy.core.g1 import G1_LEGS, G1_MOTORS

FRAMEWORK = "unitree_rl_gym deploy config"
PERIOD = 0.8  # s: the gait period the family's deploy scripts hard-code
SCALE_KEYS = ("ang_vel_scale", "dof_pos_scale", "dof_vel_scale", "action_scale", "cmd_scale")
MUJOCO_KEYS = (
    *SCALE_KEYS,
    "policy_path",
    "xml_path",
    "simulation_duration",
    "simulation_dt",
    "control_decimation",
    "kps",
    "kds",
    "default_angles",
    "num_actions",
    "num_obs",
    "cmd_init",
)
REAL_KEYS = (
    *SCALE_KEYS,
    "control_dt",
    "msg_type",
    "imu_type",
    "lowcmd_topic",
    "lowstate_topic",
    "policy_path",
    "leg_joint2motor_idx",
    "kps",
    "kds",
    "default_angles",
    "arm_waist_joint2motor_idx",
    "arm_waist_kps",
    "arm_waist_kds",
    "arm_waist_target",
    "num_actions",
    "num_obs",
    "max_cmd",
)
REAL_SIM_DT = 0.005  # s: deploy_real gives only control_dt; the project's physics step


def is_rl_gym(cfg: Any) -> bool:
    """The keys that decide: `num_obs`, `num_actions`, `kps` and `default_angles`."""
    return isinstance(cfg, dict) and {"num_obs", "num_actions", "kps", "default_angles"} <= set(cfg)


def _motor_map(cfg: dict, key: str, n: int, w: str) -> list[int]:
    ids = require(cfg, key, w)
    if (
        not isinstance(ids, list)
        or len(ids) != n
        or not all(isinstance(i, int) and not isinstance(i, bool) for i in ids)
    ):
        raise CmrError(f"{w}: {key} must be {n} motor indices, found {ids!r}")
    if len(set(ids)) != n or not all(0 <= i < len(G1_MOTORS) for i in ids):
        raise CmrError(f"{w}: {key} must be distinct motor indices in 0..{len(G1_MOTORS) - 1}, found {ids}")
    return ids


def build(cfg: dict, where: str) -> Built:
    w = where
    real = "leg_joint2motor_idx" in cfg or "control_dt" in cfg
    refuse_unknown(cfg, REAL_KEYS if real else MUJOCO_KEYS, w)
    n_act = checks.integer(f"{w}: num_actions", require(cfg, "num_actions", w), 1, 64)
    n_obs = checks.integer(f"{w}: num_obs", require(cfg, "num_obs", w), 1, 100_000)
    if n_act != len(G1_LEGS) or n_obs != 9 + 3 * n_act + 2:
        raise CmrError(
            f"{w}: num_actions {n_act}, num_obs {n_obs}: the family's G1 layout is 12 actions and 47 observations "
            "(other robots' layouts are not supported)"
        )
    src = "unitree_rl_gym config"
    out = Built(FRAMEWORK + (" (deploy_real)" if real else " (deploy_mujoco)"))
    out.set("version", 1, "the contract format")
    out.set("name", "unitree-rl-gym-g1-12dof", "the framework")
    legs = [G1_MOTORS[i] for i in _motor_map(cfg, "leg_joint2motor_idx", n_act, w)] if real else list(G1_LEGS)
    kp, kd = numbers(cfg, "kps", w, n_act), numbers(cfg, "kds", w, n_act)
    default = numbers(cfg, "default_angles", w, n_act)
    joints, how = list(legs), ("leg_joint2motor_idx through the G1 motor table" if real else "the family's 12 legs")
    if real:
        rest = [G1_MOTORS[i] for i in _motor_map(cfg, "arm_waist_joint2motor_idx", len(G1_MOTORS) - n_act, w)]
        if set(rest) & set(legs):
            raise CmrError(f"{w}: arm_waist_joint2motor_idx and leg_joint2motor_idx share a motor")
        m = len(rest)
        joints += rest
        kp += numbers(cfg, "arm_waist_kps", w, m)
        kd += numbers(cfg, "arm_waist_kds", w, m)
        default += numbers(cfg, "arm_waist_target", w, m)
        how += "; waist and arms from arm_waist_joint2motor_idx, held at arm_waist_target"
    out.set("joint_names", joints, f"{src}: {how}")
    out.set("default_pos", default, f"{src} default_angles" + (" + arm_waist_target" if real else ""))
    out.set("kp", kp, f"{src} kps" + (" + arm_waist_kps" if real else ""))
    out.set("kd", kd, f"{src} kds" + (" + arm_waist_kds" if real else ""))
    out.set("action_joints", legs, f"{src}: the legs")
    out.set("obs_joints", legs, f"{src}: the legs")
    out.set("action_scale", checks.number(f"{w}: action_scale", require(cfg, "action_scale", w), 0.0, lo_open=True),
            f"{src} action_scale")
    if real:
        dt = checks.number(f"{w}: control_dt", require(cfg, "control_dt", w), 0.0, lo_open=True)
        dec = dt / REAL_SIM_DT
        if abs(dec - round(dec)) > 1e-6 or round(dec) < 1:
            raise CmrError(f"{w}: control_dt {dt:g} s is not a whole number of {REAL_SIM_DT:g} s physics steps")
        out.set("sim_dt", REAL_SIM_DT, "not in deploy_real's config: the project's physics step")
        out.set("decimation", int(round(dec)), f"{src} control_dt {dt:g} s / sim_dt")
        mx = numbers(cfg, "max_cmd", w, 3)
        if min(mx) < 0:
            raise CmrError(f"{w}: max_cmd must be >= 0, found {mx}")
        out.set("commands", {"vx": [-mx[0], mx[0]], "vy": [-mx[1], mx[1]], "yaw": [-mx[2], mx[2]]},
                f"{src} max_cmd: command = stick x max_cmd")
    else:
        out.set("sim_dt", checks.number(f"{w}: simulation_dt", require(cfg, "simulation_dt", w), 0.0, lo_open=True),
                f"{src} simulation_dt")
        out.set("decimation", checks.integer(f"{w}: control_decimation", require(cfg, "control_decimation", w), 1),
                f"{src} control_decimation")
    scale = {k: checks.number(f"{w}: {k}", require(cfg, k, w)) for k in SCALE_KEYS if k != "cmd_scale"}
    cmd_scale = numbers(cfg, "cmd_scale", w, 3)
    # deploy_real feeds stick * max_cmd * cmd_scale: the command (stick * max_cmd) times cmd_scale, as here
    terms = [
        {"name": "base_ang_vel", "scale": scale["ang_vel_scale"]},
        {"name": "projected_gravity"},
        {"name": "command", "scale": cmd_scale},
        {"name": "dof_pos", "scale": scale["dof_pos_scale"]},
        {"name": "dof_vel", "scale": scale["dof_vel_scale"]},
        {"name": "last_action"},
        {"name": "sin_phase"},
        {"name": "cos_phase"},
    ]
    out.set("terms", terms, f"the family's deploy script's 47 values, scales from {src}")
    out.set("phase", {"period": PERIOD, "offsets": [0.0], "stand_threshold": 0.0, "stand_value": 0.0},
            "the family's deploy scripts: period 0.8 s from 0, never held")
    if not real:
        out.set("locked_joints", {j: 0.0 for j in G1_MOTORS if j not in legs},
                "the family's 12-DOF model has no waist or arm joints: welded at 0 rad")
    return out
