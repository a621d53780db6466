"""Write the G1 variants' models beside the project's G1 (robots/g1_mjcf/): g1_23dof.xml (mode_machine 4
and 10) and g1_29dof_lock_waist.xml (6, 12, 14, 16), each the project's g1_29dof.xml with the variant's
absent or locked joints welded at 0 rad (`sim.mjcf.weld_joint`: the child body attached rigidly to its
parent where the joint at 0 puts it, the joint's actuator removed), as the vendor's files differ:
unitree_mujoco's g1_23dof.xml has no waist roll or pitch joint and no wrist pitch or yaw joint (the
torso fused on the waist yaw joint, the hand on the wrist roll link); unitree_ros's
g1_29dof_lock_waist.urdf makes the waist roll and pitch joints fixed. Bodies, masses and inertias stay the
29-DOF model's (the vendor's 23-DOF forearm and rubber hand differ by their own figures, not reproduced).
tests/sim/test_variant_models.py checks that the shipped files are what this writes.

    python tools/maintain/write_variants.py
"""

from __future__ import annotations

from pathlib import Path

from cmr_deploy.core.g1_variants import VARIANTS
from cmr_deploy.core.robot_file import DEFAULT_ROBOT, ROBOTS_DIR, load_spec

# model file -> (the variant it stands for, what it says of itself)
MODELS = {"g1_23dof.xml": 4, "g1_29dof_lock_waist.xml": 6}


def variant_xml(mode_machine: int) -> str:
    """The project's G1 with the variant's absent and locked joints welded at 0, as MJCF text."""
    from cmr_deploy.sim.mjcf import weld_joint

    v = VARIANTS[mode_machine]
    assert v.evaluate_on, v.name
    same = [m for m, x in VARIANTS.items() if x.evaluate_on == v.evaluate_on]
    spec = load_spec(DEFAULT_ROBOT)
    joints = {j.name: j for j in spec.joints}
    for name in v.unusable():
        weld_joint(spec, joints[name], 0.0)
    spec.modelname = Path(v.evaluate_on).stem
    welded = ", ".join(v.unusable())
    head = (f"<!--\n  {spec.modelname}, the G1 of mode_machine {', '.join(map(str, same))}: written by "
            f"tools/maintain/write_variants.py from g1_29dof.xml, never edited by hand.\n  Welded at 0 rad "
            f"(the joint removed, its child body fixed to its parent, its actuator gone): {welded}.\n  As the "
            "vendor's files differ from its 29-DOF: the joints are not there; bodies, masses and inertias are "
            "the 29-DOF model's.\n-->\n")
    return head + spec.to_xml()


def main() -> None:
    for name, mm in MODELS.items():
        (ROBOTS_DIR / name).write_text(variant_xml(mm))
        print(f"wrote {ROBOTS_DIR / name}")


if __name__ == "__main__":
    main()
