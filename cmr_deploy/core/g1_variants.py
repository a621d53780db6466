"""The G1's variants by `mode_machine`, the number its LowState reports: which motors it has, which are
locked, its hip gear ratios and wrist motors, the vendor's model file for it and the project's model to
evaluate a policy on (robots/g1_mjcf/: the 29-DOF G1 with the variant's absent and locked joints welded,
tools/maintain/write_variants.py).

From the vendor's table (unitree_ros, robots/g1_description/README.md): 4 and 10 are 23-DOF (one waist
joint, five per arm: no waist roll or pitch, no wrist pitch or yaw); 5, 11, 13, 15 are 29-DOF; 6, 12, 14,
16 are 29-DOF with the waist roll and pitch locked by the waist fastener; 9 is the dual-arm upper body
(no legs, no waist); 1-3 are deprecated. Motor names are `core.g1`'s (the 29-DOF motor order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cmr_deploy.core.g1 import G1_LEGS, G1_MOTORS

_WAIST_RP = ("waist_roll_joint", "waist_pitch_joint")
_WRISTS_PY = tuple(f"{s}_wrist_{j}_joint" for s in ("left", "right") for j in ("pitch", "yaw"))


@dataclass(frozen=True)
class Variant:
    mode_machine: int
    name: str
    model: str  # the vendor's MJCF/URDF for it (g1_description)
    absent: tuple[str, ...] = ()  # motors the robot does not have
    locked: tuple[str, ...] = ()  # motors that are there but held by the mechanism (never drive them)
    hip_gears: tuple[float, float] | None = None  # hip pitch, hip roll gear ratios
    wrist_motor: str | None = None
    evaluate_on: str = "g1_29dof.xml"  # the project's model of it (robots/g1_mjcf/; "" none: no legs)

    def unusable(self) -> tuple[str, ...]:
        """The motors no frame may make stiff: absent or locked."""
        return self.absent + self.locked

    def off_mask(self) -> np.ndarray:
        """Per G1 motor (motor order): True for an absent or locked motor (sent kp = kd = 0)."""
        off = set(self.unusable())
        return np.array([m in off for m in G1_MOTORS])


def _v(mm, name, model, absent=(), locked=(), gears=None, wrist=None) -> Variant:
    evaluate_on = ("g1_23dof.xml" if "wrist" in str(absent) else "" if "waist_yaw_joint" in absent
                   else "g1_29dof_lock_waist.xml" if locked else "g1_29dof.xml")
    return Variant(mm, name, model, tuple(absent), tuple(locked), gears, wrist, evaluate_on)


VARIANTS: dict[int, Variant] = {v.mode_machine: v for v in (
    _v(4, "G1 23-DOF (rev 1.0)", "g1_23dof_rev_1_0", _WAIST_RP + _WRISTS_PY, (), (14.3, 22.5)),
    _v(5, "G1 29-DOF (rev 1.0)", "g1_29dof_rev_1_0", (), (), (14.3, 22.5), "4010"),
    _v(6, "G1 29-DOF, waist locked (rev 1.0)", "g1_29dof_lock_waist_rev_1_0", (), _WAIST_RP, (14.3, 22.5), "4010"),
    _v(9, "G1 dual-arm upper body", "g1_dual_arm", G1_LEGS + ("waist_yaw_joint",) + _WAIST_RP, (), None, "4010"),
    _v(10, "G1 23-DOF (mode 10)", "g1_23dof_mode_10", _WAIST_RP + _WRISTS_PY, (), (22.5, 22.5)),
    _v(11, "G1 29-DOF (mode 11)", "g1_29dof_mode_11", (), (), (22.5, 22.5), "4010"),
    _v(12, "G1 29-DOF, waist locked (mode 12)", "g1_29dof_mode_12", (), _WAIST_RP, (22.5, 22.5), "4010"),
    _v(13, "G1 29-DOF (mode 13)", "g1_29dof_mode_13", (), (), (14.3, 22.5), "5010"),
    _v(14, "G1 29-DOF, waist locked (mode 14)", "g1_29dof_mode_14", (), _WAIST_RP, (14.3, 22.5), "5010"),
    _v(15, "G1 29-DOF (mode 15)", "g1_29dof_mode_15", (), (), (22.5, 22.5), "5010"),
    _v(16, "G1 29-DOF, waist locked (mode 16)", "g1_29dof_mode_16", (), _WAIST_RP, (22.5, 22.5), "5010"),
)}
DEPRECATED = {1: "g1_23dof", 2: "g1_29dof", 3: "g1_29dof_lock_waist"}  # the vendor's deprecated revisions


def unknown(mode_machine: int) -> Variant:
    """A mode_machine the table does not know, accepted by --mode-machine: the 29 motors, none locked."""
    return Variant(mode_machine, f"mode_machine {mode_machine} (not in the vendor's table; --mode-machine)", "")
