"""A tracking policy's own termination rule, as its training ended an episode that lost the clip: a clip
episode in cmr-sim2sim ends there too (not completed), beside the clip's end and a fall.

- Isaac Lab's tracking task (whole_body_tracking's tracking_env_cfg, mjlab's tracking task, unitree_rl_lab's
  mimic): the anchor's height off the reference's by more than 0.25 m (`bad_anchor_pos_z_only`), the
  z components of gravity in the two anchors' frames apart by more than 0.8 (`bad_anchor_ori`), or an
  ankle's or a wrist's height off by more than 0.25 m (`bad_motion_body_pos_z_only`).
- holosoma's whole-body tracking (holosoma config_values/wbt/g1/termination.py, `BadTracking`): the
  anchor off by more than 0.5 m, gravity's z components apart by more than 0.8, or an ankle or a wrist off
  by more than 0.25 m (3D) from the reference body placed at the robot's anchor and heading (its
  `body_pos_relative_w`). Its anchor's distance is the 3D one there; here only its height counts: its
  policies observe no global position and its training episodes (reset onto the reference) are shorter
  than a whole clip, so the horizontal drift over a clip is reported (the drift metric), not judged.

Heights are the robot's from its start against the clip's started where the robot's anchor started (as the
metrics take them); the end bodies are checked where the model gives the clip's bodies."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_deploy.policy.motion import placed

END_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link", "left_wrist_yaw_link", "right_wrist_yaw_link")


@dataclass(frozen=True)
class Rule:
    name: str
    anchor_z_m: float  # the anchor's height error beyond which the episode ends
    gravity_z: float  # |z of gravity in the reference anchor's frame - in the robot's| beyond which it ends
    end_body_m: float  # an end body's position error beyond which it ends
    end_z_only: bool  # that error is the height's alone (else the 3D distance)


ISAAC_LAB = Rule("Isaac Lab's tracking terminations", 0.25, 0.8, 0.25, True)
HOLOSOMA = Rule("holosoma's BadTracking", 0.5, 0.8, 0.25, False)


def rule_for(framework: str | None) -> Rule:
    """The termination rule of the framework that trained the policy (holosoma's for its WBT policies,
    else Isaac Lab's tracking task's, which BeyondMimic, mjlab and unitree_rl_lab's mimic share)."""
    return HOLOSOMA if framework == "Holosoma WBT" else ISAAC_LAB


def end_errors(x: np.ndarray, x_anchor: np.ndarray, ref_bodies: np.ndarray, ref_anchor: np.ndarray,
               head: np.ndarray, dz: float) -> np.ndarray:
    """(E, 3) m: the robot's end bodies at `x` from the reference's placed at the robot's anchor (horizontal)
    and heading (`head`, the clip's re-heading), their heights the clip's own shifted by `dz` (the start's
    offset between the robot's anchor and the clip's)."""
    p = placed(ref_bodies, ref_anchor, x_anchor, head)
    p[:, 2] = ref_bodies[:, 2] + dz
    return x - p


def lost(rule: Rule, anchor_z_err: float, rot_robot: np.ndarray, rot_ref: np.ndarray,
         end_err: np.ndarray | None) -> str | None:
    """Why the episode ends by `rule` (None: it goes on). `anchor_z_err` m, the robot's anchor height from
    the reference's; `rot_*` (3, 3) the anchors' body -> world rotations; `end_err` (E, 3) m (`end_errors`),
    or None where the model gives no body."""
    z = abs(anchor_z_err)
    if z > rule.anchor_z_m:
        return f"tracking lost: the anchor's height {z:.2f} m off (> {rule.anchor_z_m:g} m, {rule.name})"
    g = abs(float(rot_ref[2, 2] - rot_robot[2, 2]))  # gravity's z in each anchor's frame is -R[2, 2]
    if g > rule.gravity_z:
        return f"tracking lost: gravity's z in the anchor's frame {g:.2f} off (> {rule.gravity_z:g}, {rule.name})"
    if end_err is not None and len(end_err):
        d = np.abs(end_err[:, 2]) if rule.end_z_only else np.linalg.norm(end_err, axis=1)
        if d.max() > rule.end_body_m:
            return f"tracking lost: an end body {d.max():.2f} m off (> {rule.end_body_m:g} m, {rule.name})"
    return None
