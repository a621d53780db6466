"""Write the project's G1 joint-limits table (robots/g1_mjcf/g1_29dof.limits.json) from its MJCF compiled
by MuJoCo: the robot's runtime reads the table, so it needs no MuJoCo (tests/real/test_limits.py checks
that the two agree). Run after any change to robots/g1_mjcf/g1_29dof.xml.

    python tools/maintain/write_limits.py
"""

from cmr_deploy.core.robot_file import compile_robot
from cmr_deploy.core.robot_limits import TABLE, JointLimits

if __name__ == "__main__":
    TABLE.write_text(JointLimits.from_model(compile_robot()).to_json())
    print(f"wrote {TABLE}")
