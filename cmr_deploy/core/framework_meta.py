"""Contract fields from the ONNX metadata that other frameworks' exporters write.

- Holosoma (`holosoma-inference` models): `dof_names`, `kp`, `kd` (JSON lists, per joint, in the
  action order), `command_ranges` (JSON). It says nothing of the observation, the default pose, the
  action scale or the control rate.
- mjlab (`attach_metadata_to_onnx`): `joint_names`, `joint_stiffness`, `joint_damping`,
  `default_joint_pos`, `action_scale` (comma-separated lists or a number), `observation_names`
  (the policy's observation terms, in order), `command_names`. It says nothing of the control rate
  or of observation scales and history.
- BeyondMimic (whole_body_tracking's `attach_onnx_metadata`, mjlab's tracking task): mjlab's keys (lists
  as comma-separated strings, numbers with 3 decimals, Isaac Lab's joint order) and `anchor_body_name`,
  `body_names`, `observation_history_lengths`; the observation terms in their declared order; the clip in
  the model (`time_step` in; `joint_pos`, `joint_vel`, and `body_pos_w`, `body_quat_w` (w x y z) with a
  row per tracked body out). Its rate is whole_body_tracking's task's, 50 Hz, which the metadata omits.

What a framework's metadata lacks comes from `--contract FILE.toml`, which may then hold only those
keys (its keys win over the metadata's); what neither gives is named in one error line.
"""

from __future__ import annotations

import json

from cmr_deploy.core.errors import CmrError

# keys a contract needs that have no safe default when a policy comes from elsewhere
REQUIRED = ("joint_names", "default_pos", "kp", "kd", "terms", "action_scale", "sim_dt", "decimation")
# mjlab observation term -> cmr-deploy term
MJLAB_TERMS = {
    "base_lin_vel": "base_lin_vel",
    "base_ang_vel": "base_ang_vel",
    "projected_gravity": "projected_gravity",
    "joint_pos": "dof_pos",
    "joint_pos_rel": "dof_pos",
    "joint_vel": "dof_vel",
    "joint_vel_rel": "dof_vel",
    "actions": "last_action",
    "last_action": "last_action",
    "command": "command",
    "velocity_commands": "command",
    "twist": "command",
}


def _json_list(meta: dict, key: str, where: str) -> list:
    try:
        v = json.loads(meta[key])
    except json.JSONDecodeError:
        raise CmrError(f"{where}: metadata '{key}' is not a JSON list") from None
    if not isinstance(v, list):
        raise CmrError(f"{where}: metadata '{key}' is not a JSON list")
    return v


def _csv(meta: dict, key: str, numbers: bool, where: str) -> list:
    items = [x.strip() for x in meta[key].strip().strip("[]").split(",") if x.strip()]
    if not numbers:
        return [x.strip("'\"") for x in items]
    try:
        return [float(x) for x in items]
    except ValueError:
        raise CmrError(f"{where}: metadata '{key}' is not a list of numbers") from None


def from_metadata(meta: dict[str, str], where: str) -> tuple[str, dict] | None:
    """(framework, contract fields) from a recognized framework's metadata, or None."""
    if "dof_names" in meta and "kp" in meta and "kd" in meta:
        raw = {k2: _json_list(meta, k1, where) for k1, k2 in (("dof_names", "joint_names"), ("kp", "kp"), ("kd", "kd"))}
        wbt = _holosoma_wbt(meta, raw, where)
        return ("Holosoma WBT", wbt) if wbt is not None else ("Holosoma", raw)
    if "joint_names" in meta and "joint_stiffness" in meta:
        raw = {
            "joint_names": _csv(meta, "joint_names", False, where),
            "kp": _csv(meta, "joint_stiffness", True, where),
        }
        if "joint_damping" in meta:
            raw["kd"] = _csv(meta, "joint_damping", True, where)
        if "default_joint_pos" in meta:
            raw["default_pos"] = _csv(meta, "default_joint_pos", True, where)
        if "action_scale" in meta:
            scale = _csv(meta, "action_scale", True, where)
            raw["action_scale"] = scale[0] if len(scale) == 1 else scale
        if "observation_names" in meta and _is_tracking(_csv(meta, "observation_names", False, where)):
            return "BeyondMimic", _beyondmimic(meta, raw, where)
        if "observation_names" in meta:
            names = _csv(meta, "observation_names", False, where)
            unknown = [n for n in names if n not in MJLAB_TERMS]
            if unknown:
                raise CmrError(
                    f"{where}: mjlab observation term '{unknown[0]}' has no cmr-deploy equivalent; give 'terms' "
                    "in --contract FILE.toml"
                )
            raw["terms"] = [{"name": MJLAB_TERMS[n]} for n in names]
        return "mjlab", raw
    return None


# BeyondMimic's tracking terms -> cmr-deploy's (motion_tracking_controller takes holosoma's spellings too)
BEYONDMIMIC_TERMS = {**MJLAB_TERMS, "command": "motion_command", "motion_anchor_pos_b": "motion_anchor_pos_b",
                     "motion_ref_pos_b": "motion_anchor_pos_b", "motion_anchor_ori_b": "motion_ref_ori_b",
                     "motion_ref_ori_b": "motion_ref_ori_b"}
# whole_body_tracking's tracking task (tracking_env_cfg.py: sim dt 0.005 s, decimation 4), every G1 task's
BEYONDMIMIC_RATE = {"sim_dt": 0.005, "decimation": 4}


def _is_tracking(names: list[str]) -> bool:
    return any(n in ("motion_anchor_ori_b", "motion_ref_ori_b") for n in names)


def _beyondmimic(meta: dict[str, str], raw: dict, where: str) -> dict:
    """A BeyondMimic tracking policy's whole contract: the terms in their order, the clip's [motion] table
    (its anchor's row among `body_names`), 50 Hz unless --contract says otherwise."""
    names = _csv(meta, "observation_names", False, where)
    unknown = [n for n in names if n not in BEYONDMIMIC_TERMS]
    if unknown:
        raise CmrError(f"{where}: BeyondMimic observation term '{unknown[0]}' has no cmr-deploy equivalent")
    if "observation_history_lengths" in meta:
        longer = [n for n, h in zip(names, _csv(meta, "observation_history_lengths", True, where)) if h != 1]
        if longer:
            raise CmrError(f"{where}: BeyondMimic term '{longer[0]}' has a history: expected 1 (none)")
    if "anchor_body_name" not in meta or "body_names" not in meta:
        key = "anchor_body_name" if "anchor_body_name" not in meta else "body_names"
        raise CmrError(f"{where}: BeyondMimic metadata lacks '{key}' (an older export): re-export the policy with "
                       "whole_body_tracking's current exporter")
    anchor, bodies = meta["anchor_body_name"].strip(), _csv(meta, "body_names", False, where)
    if anchor not in bodies:
        raise CmrError(f"{where}: BeyondMimic anchor_body_name '{anchor}' is not one of its body_names")
    rule = "whole_body_tracking's tracking task (sim dt 0.005 s, decimation 4: 50 Hz; its metadata has no rate)"
    return {**raw, **BEYONDMIMIC_RATE, "obs_input": "obs", "action_output": "actions",
            "terms": [{"name": BEYONDMIMIC_TERMS[n]} for n in names],
            "motion": {"anchor_body": anchor, "anchor_index": bodies.index(anchor), "body_names": bodies,
                       "anchor_pos_output": "body_pos_w",
                       "anchor_quat_output": "body_quat_w", "quat_order": "wxyz", "timing_rule": rule,
                       "action_scale_rule": "the model's action_scale metadata"}}


# holosoma's whole-body-tracking observation terms -> cmr-deploy's (holosoma concatenates them sorted by name)
HOLOSOMA_WBT_TERMS = {"actions": "last_action", "base_ang_vel": "base_ang_vel", "dof_pos": "dof_pos",
                      "dof_vel": "dof_vel", "motion_command": "motion_command", "motion_ref_ori_b": "motion_ref_ori_b"}


def _holosoma_wbt(meta: dict[str, str], raw: dict, where: str) -> dict | None:
    """A holosoma whole-body-tracking policy's whole contract from its `experiment_config` (the actor's
    terms in sorted order, their scales, the default pose, the action scale, physics rate, decimation, and
    the clip's [motion] table); None when the metadata is not a motion-tracking one."""
    try:
        ec = json.loads(meta.get("experiment_config", "null"))
        group = ec["observation"]["groups"]["actor_obs"]
        terms, robot = group["terms"], ec["robot"]
    except (json.JSONDecodeError, KeyError, TypeError):
        return None
    if "motion_command" not in terms:
        return None
    unknown = sorted(set(terms) - set(HOLOSOMA_WBT_TERMS))
    if unknown:
        raise CmrError(f"{where}: holosoma observation term '{unknown[0]}' has no cmr-deploy equivalent")
    if group.get("history_length", 1) != 1:
        raise CmrError(f"{where}: holosoma history_length {group['history_length']}: expected 1 (no history)")
    joints, kp = raw["joint_names"], raw["kp"]
    try:
        ctl, sim = robot["control"], ec["simulator"]["config"]["sim"]
        default = [float(robot["init_state"]["default_joint_angles"][j]) for j in joints]
        effort = dict(zip(robot["dof_names"], robot["dof_effort_limit_list"], strict=True))
        if "action_scale" in meta:
            scale, rule = _json_list(meta, "action_scale", where), "the model's action_scale metadata"
        elif ctl.get("action_scales_by_effort_limit_over_p_gain"):  # holosoma_inference's legacy table
            scale = [ctl["action_scale"] * effort[j] / k for j, k in zip(joints, kp, strict=True)]
            rule = f"{ctl['action_scale']:g} x effort / kp per joint (the training config's rule; no action_scale)"
        else:
            scale, rule = float(ctl["action_scale"]), "the training config's action_scale"
        ref = ec["command"]["setup_terms"]["motion_command"]["params"]["motion_config"]["body_name_ref"][0]
        fields = {"default_pos": default, "action_scale": scale, "sim_dt": 1.0 / float(sim["fps"]),
                  "decimation": int(sim["control_decimation"]),
                  "action_clip": float(ctl["action_clip_value"]) if ctl.get("clip_actions") else None}
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as e:
        raise CmrError(f"{where}: holosoma experiment_config lacks what a motion policy needs ({e!r})") from None
    order = sorted(terms)  # holosoma's concatenation order (managers/observation/manager.py)
    return {**raw, **fields, "obs_input": "obs", "action_output": "actions",
            "terms": [{"name": HOLOSOMA_WBT_TERMS[t], "scale": float(terms[t].get("scale", 1.0))} for t in order],
            "motion": {"anchor_body": ref, "action_scale_rule": rule}}


def merged_contract_fields(meta: dict[str, str], given: dict | None, where: str) -> tuple[dict, str | None]:
    """The contract fields: the framework metadata's, overridden by `given` (a TOML table); raises
    CmrError naming what is still missing and which --contract keys supply it."""
    found = from_metadata(meta, where)
    if found is None:  # a plain ONNX model: the TOML is the whole contract (its documented defaults apply)
        if given is None:
            raise CmrError(
                f"policy file {where}: no 'cmr_contract' metadata; give its contract with --contract FILE.toml"
            )
        return given, None
    framework, base = found
    raw = {**base, **(given or {})}
    for k, v in (given or {}).items():  # a table (as [motion]) overrides the metadata's key by key, not whole
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            raw[k] = {**base[k], **v}
    if given and ("sim_dt" in given or "decimation" in given) and isinstance(raw.get("motion"), dict):
        raw["motion"] = {**raw["motion"], "timing_rule": ""}  # the rate is --contract's, not the framework's
    missing = [k for k in REQUIRED if k not in raw]
    if missing:
        raise CmrError(
            f"policy file {where}: {framework} metadata gives {', '.join(base)}; the contract lacks "
            f"{', '.join(missing)}: give {'them' if len(missing) > 1 else 'it'} in --contract FILE.toml"
        )
    return raw, framework
