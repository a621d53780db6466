"""unitree_rl_lab's (and unitree_rl_mjlab's) `params/deploy.yaml`, written by its `export_deploy_cfg.py`
next to every exported policy and read by its C++ deploy, as a contract.

What the file holds and how it maps (the C++ deploy's reading, `ObservationManager` and `JointAction`):
- `joint_ids_map`: for each policy joint (the articulation's order), its SDK motor index: the joint's
  name is the G1 motor table's (`core.g1`); a permutation of the motors.
- `stiffness`, `damping`: SDK (motor) order -> kp, kd per policy joint.
- `default_joint_pos`: policy order. `step_dt`: the policy period (the simulation dt is not in the
  file: the project's 0.005 s, decimation step_dt / 0.005).
- `commands.base_velocity.ranges` (lin_vel_x, lin_vel_y, ang_vel_z; heading null) -> `commands`.
- `actions.JointPositionAction`: target = raw * scale + offset, then clipped per joint to `clip`
  (on the target). The contract clips the raw action symmetrically before the scale, so a clip is
  taken only where it is the same bound (|clip - offset| / scale equal on both sides, for every
  joint); else refused.
- `observations`: terms in order, each `params`, `scale` (per value), `clip` ([low, high], applied
  before the scale), `history_length` (Isaac Lab's per-term circular buffer: term-major, oldest
  frame first, filled with the first frame at reset - the contract's term_major history with
  newest_first false). All terms share one history length, or the file is refused.
- A mimic policy's (its deploy's State_Mimic): the terms `motion_command` and `motion_anchor_ori_b`
  (params command_name: motion), `commands: {}`; the ONNX is a plain policy, the clip a motion CSV
  given at run time (`--motion`, policy.motion_file), the anchor torso_link (the mimic tasks').
"""

from __future__ import annotations

import math
import re
from typing import Any

from cmr_deploy.core import checks
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.frameworks.built import Built, is_int_list, numbers, refuse_unknown, require, uniform
from cmr_deploy.core.frameworks.yaml_file import ALL
from cmr_deploy.core.g1 import G1_MOTORS

FRAMEWORK = "unitree_rl_lab deploy.yaml"
SIM_DT = 0.005  # s: not in deploy.yaml; Isaac Lab's and the project's physics step
TOP_KEYS = (
    "joint_ids_map",
    "step_dt",
    "stiffness",
    "damping",
    "default_joint_pos",
    "commands",
    "actions",
    "observations",
)
ACTION_KEYS = ("clip", "joint_names", "scale", "offset", "joint_ids")
OBS_KEYS = ("params", "clip", "scale", "history_length")
# Isaac Lab observation function -> the contract's term, and the params it may carry
TERMS = {
    "base_ang_vel": ("base_ang_vel", {}),
    "base_lin_vel": ("base_lin_vel", {}),
    "projected_gravity": ("projected_gravity", {}),
    "velocity_commands": ("command", {"command_name": "base_velocity"}),
    "generated_commands": ("command", {"command_name": "base_velocity"}),
    "joint_pos_rel": ("dof_pos", {}),
    "joint_vel_rel": ("dof_vel", {}),
    "last_action": ("last_action", {}),
    "motion_command": ("motion_command", {"command_name": "motion"}),
    "motion_anchor_ori_b": ("motion_ref_ori_b", {"command_name": "motion"}),
}
MIMIC_ANCHOR = "torso_link"  # unitree_rl_lab's mimic tasks (tasks/mimic/.../tracking_env_cfg.py)
GAIT_PHASE = "gait_phase"  # [sin, cos] of one phase, period from params (unitree_rl_lab's deploy)


def is_deploy_yaml(cfg: Any) -> bool:
    """The keys that decide: `joint_ids_map` with `observations` and `actions`."""
    return isinstance(cfg, dict) and {"joint_ids_map", "observations", "actions"} <= set(cfg)


def _joint_map(cfg: dict, w: str) -> list[int]:
    ids = require(cfg, "joint_ids_map", w)
    if not is_int_list(ids):
        raise CmrError(f"{w}: joint_ids_map must be a list of motor indices, found {ids!r}")
    if sorted(ids) != list(range(len(G1_MOTORS))):
        dup = next((i for i in ids if ids.count(i) > 1), None)
        why = f"motor {dup} twice" if dup is not None else f"{len(ids)} entries"
        bad = [i for i in ids if not 0 <= i < len(G1_MOTORS)]
        why = f"motor index {bad[0]} outside 0..{len(G1_MOTORS) - 1}" if bad else why
        raise CmrError(f"{w}: joint_ids_map is not a permutation of the G1's {len(G1_MOTORS)} motors ({why})")
    return ids


def _action(cfg: dict, joints: list[str], default: list[float], out: Built, w: str) -> None:
    actions = require(cfg, "actions", w)
    if not isinstance(actions, dict) or list(actions) != ["JointPositionAction"]:
        found = list(actions) if isinstance(actions, dict) else actions
        raise CmrError(f"{w}: actions must hold exactly one term, JointPositionAction, found {found!r}")
    a, wa = actions["JointPositionAction"], f"{w}: actions.JointPositionAction"
    if not isinstance(a, dict):
        raise CmrError(f"{wa} must be a table")
    refuse_unknown(a, ACTION_KEYS, wa)
    ids = a.get("joint_ids", ALL)
    pats = a.get("joint_names", [".*"])
    if ids == ALL or ids is None:  # the whole range (a mimic deploy.yaml writes null)
        if not isinstance(pats, list) or not all(isinstance(p, str) for p in pats):
            raise CmrError(f"{wa}: joint_names must be a list of patterns, found {pats!r}")
        sel = [j for j in joints if any(re.fullmatch(p, j) for p in pats)]
    elif isinstance(ids, list) and all(isinstance(i, int) and 0 <= i < len(joints) for i in ids):
        sel = [joints[i] for i in ids]
    else:
        raise CmrError(f"{wa}: joint_ids must be a list of joint indices or the whole range, found {ids!r}")
    if not sel:
        raise CmrError(f"{wa}: joint_names {pats!r} match no joint")
    scale = numbers(a, "scale", wa, len(sel))
    offset = numbers(a, "offset", wa, len(sel))
    if any(s <= 0 for s in scale):
        raise CmrError(f"{wa}: scale must be > 0 for every joint, found {min(scale):g}")
    src = "deploy.yaml actions.JointPositionAction"
    out.set("action_joints", sel, f"{src}.joint_names / joint_ids, in the policy's joint order")
    out.set("action_scale", uniform(scale), f"{src}.scale")
    by_name = dict(zip(joints, default))
    if any(abs(o - by_name[j]) > 1e-6 for o, j in zip(offset, sel)):
        out.set("action_offset", offset, f"{src}.offset (not the default pose)")
    clip = a.get("clip")
    if clip is not None:
        if not isinstance(clip, list) or len(clip) != len(sel):
            raise CmrError(f"{wa}: clip must be one [low, high] per action joint, found {clip!r}")
        c = set()
        for j, (bounds, o, s) in enumerate(zip(clip, offset, scale)):
            lo, hi = numbers({"clip": bounds}, "clip", f"{wa} joint {sel[j]}", 2)
            c |= {round((hi - o) / s, 9), round((o - lo) / s, 9)}
        if len(c) != 1:
            raise CmrError(
                f"{wa}: clip bounds the target per joint in a way the contract's symmetric action clip cannot "
                "express (|clip - offset| / scale differs between joints or sides)"
            )
        out.set("action_clip", c.pop(), f"{src}.clip, as |clip - offset| / scale")


def _observations(cfg: dict, n_obs_joints: int, out: Built, w: str) -> None:
    obs = require(cfg, "observations", w)
    if not isinstance(obs, dict) or not obs:
        raise CmrError(f"{w}: observations must be a table of terms, found {obs!r}")
    terms, lengths, phase = [], set(), None
    for name, t in obs.items():
        wt = f"{w}: observations.{name}"
        if name not in TERMS and name != GAIT_PHASE:
            raise CmrError(f"{wt}: unknown observation term '{name}' (known: {', '.join([*TERMS, GAIT_PHASE])})")
        if not isinstance(t, dict):
            raise CmrError(f"{wt} must be a table")
        refuse_unknown(t, OBS_KEYS, wt)
        params = t.get("params") or {}
        length = t.get("history_length", 1)
        if not isinstance(length, int) or isinstance(length, bool) or length < 1:
            raise CmrError(f"{wt}: history_length must be an integer >= 1, found {length!r}")
        lengths.add((length, name))
        if name == GAIT_PHASE:
            refuse_unknown(params, ("period",), f"{wt}.params")
            period = checks.number(f"{wt}.params.period", require(params, "period", f"{wt}.params"), 0.0, lo_open=True)
            phase = {"period": period, "offsets": [0.0], "stand_threshold": 0.0, "stand_value": 0.0}
            parts, dim = ["sin_phase", "cos_phase"], 2
        else:
            term, allowed = TERMS[name]
            for k, v in params.items():
                if allowed.get(k) != v:
                    raise CmrError(f"{wt}: params.{k} = {v!r} is not supported")
            parts = [term]
            dim = {"dof_pos": n_obs_joints, "dof_vel": n_obs_joints, "last_action": None,
                   "motion_command": 2 * n_obs_joints, "motion_ref_ori_b": 6}.get(term, 3)
        scale = numbers(t, "scale", wt)
        if dim is not None and len(scale) != dim:
            raise CmrError(f"{wt}: scale has {len(scale)} values, expected {dim}")
        clip = t.get("clip")
        bound = None
        if clip is not None:  # Isaac Lab clips before the scale; the contract after: one symmetric bound
            lo, hi = numbers({"clip": clip}, "clip", wt, 2)
            if lo != -hi or len(set(scale)) != 1 or scale[0] <= 0:
                raise CmrError(
                    f"{wt}: clip {clip} is not symmetric with one positive scale: the contract cannot express it"
                )
            bound = hi * scale[0]
        for k, part in enumerate(parts):
            s = scale if len(parts) == 1 else scale[k : k + 1]
            term = {"name": part, "scale": uniform(s)}
            if bound is not None:
                term["clip"] = bound
            terms.append(term)
    if len({n for n, _ in lengths}) > 1:
        first, other = sorted(lengths)[0], sorted(lengths)[-1]
        raise CmrError(
            f"{w}: observations have different history lengths ({first[1]} {first[0]}, {other[1]} {other[0]}): "
            "the contract holds one history for all its terms"
        )
    length = lengths.pop()[0]
    src = "deploy.yaml observations (in order: scale per value, clip before the scale)"
    if phase is not None:
        out.set("phase", phase, "deploy.yaml observations.gait_phase.params.period (phase from 0, never held)")
        if length > 1:
            raise CmrError(f"{w}: observations.gait_phase with history_length {length} is not supported")
    if length == 1:
        out.set("terms", terms, src)
    else:
        out.set("terms", [{"name": "history"}], f"{src}: every term with history_length {length}")
        out.set(
            "history",
            {"length": length, "layout": "term_major", "newest_first": False, "terms": terms},
            "deploy.yaml observations.*.history_length: Isaac Lab's per-term buffers, oldest frame first",
        )


def build(cfg: dict, where: str) -> Built:
    """The contract of a deploy.yaml's policy; every unknown key, bad length or bad map in one line."""
    w = where
    refuse_unknown(cfg, TOP_KEYS, w)
    ids = _joint_map(cfg, w)
    joints = [G1_MOTORS[i] for i in ids]
    n = len(joints)
    out = Built(FRAMEWORK)
    out.set("version", 1, "the contract format")
    out.set("name", "unitree-rl-lab", "the framework")
    out.set("joint_names", joints, "deploy.yaml joint_ids_map through the G1 motor table (policy order)")
    stiffness = numbers(cfg, "stiffness", w, len(G1_MOTORS))
    damping = numbers(cfg, "damping", w, len(G1_MOTORS))
    default = numbers(cfg, "default_joint_pos", w, n)
    out.set("default_pos", default, "deploy.yaml default_joint_pos (policy order)")
    out.set("kp", [stiffness[i] for i in ids], "deploy.yaml stiffness (SDK order), through joint_ids_map")
    out.set("kd", [damping[i] for i in ids], "deploy.yaml damping (SDK order), through joint_ids_map")
    step = checks.number(f"{w}: step_dt", require(cfg, "step_dt", w), 0.0, lo_open=True)
    dec = step / SIM_DT
    if not 1 <= round(dec) <= 1000 or abs(dec - round(dec)) > 1e-6:
        raise CmrError(f"{w}: step_dt {step:g} s is not a whole number of {SIM_DT:g} s physics steps")
    out.set("sim_dt", SIM_DT, "not in deploy.yaml: Isaac Lab's physics step")
    out.set("decimation", int(round(dec)), f"deploy.yaml step_dt {step:g} s / sim_dt")
    io = "not in deploy.yaml: Isaac Lab's export_policy_as_onnx names its input obs and its output actions"
    out.set("obs_input", "obs", io)
    out.set("action_output", "actions", io)
    _commands(cfg, out, w)
    _action(cfg, joints, default, out, w)
    _observations(cfg, n, out, w)
    names = {t["name"] for t in out.table.get("terms", [])}
    if names & {"motion_command", "motion_ref_ori_b"}:
        out.set("motion", {"source": "file", "anchor_body": MIMIC_ANCHOR},
                "a mimic policy: the clip from a motion CSV (--motion), the mimic tasks' anchor torso_link")
    return out


def _commands(cfg: dict, out: Built, w: str) -> None:
    cmds = cfg.get("commands")
    if cmds is None or cmds == {}:  # a mimic policy's: its command is the clip
        return
    if not isinstance(cmds, dict) or list(cmds) != ["base_velocity"]:
        raise CmrError(f"{w}: commands must hold base_velocity only, found {cmds!r}")
    bv = cmds["base_velocity"]
    if not isinstance(bv, dict):
        raise CmrError(f"{w}: commands.base_velocity must be a table")
    refuse_unknown(bv, ("ranges",), f"{w}: commands.base_velocity")
    r = require(bv, "ranges", f"{w}: commands.base_velocity")
    wr = f"{w}: commands.base_velocity.ranges"
    if not isinstance(r, dict):
        raise CmrError(f"{wr} must be a table")
    refuse_unknown(r, ("lin_vel_x", "lin_vel_y", "ang_vel_z", "heading"), wr)
    if r.get("heading") is not None:
        raise CmrError(f"{wr}: heading commands are not supported (heading {r['heading']!r}; velocity commands only)")
    ranges = {k: numbers(r, key, wr, 2) for k, key in (("vx", "lin_vel_x"), ("vy", "lin_vel_y"), ("yaw", "ang_vel_z"))}
    for k, (lo, hi) in ranges.items():
        if lo > hi or not (math.isfinite(lo) and math.isfinite(hi)):
            raise CmrError(f"{wr}: {k} range must be [low, high] with low <= high, found {[lo, hi]}")
    out.set("commands", ranges, "deploy.yaml commands.base_velocity.ranges (lin_vel_x, lin_vel_y, ang_vel_z)")
