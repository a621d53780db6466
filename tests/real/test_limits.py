"""The robot's runtime reads the G1's joint ranges and effort limits from the table beside its MJCF; the
table is what MuJoCo compiles from the MJCF (else: python tools/maintain/write_limits.py)."""

import numpy as np

from cmr_deploy.core.robot_file import compile_robot
from cmr_deploy.core.robot_limits import TABLE, JointLimits, joint_limits


def test_the_table_is_the_compiled_model():
    table, model = joint_limits(), JointLimits.from_model(compile_robot())
    for k in ("lo", "hi", "effort"):
        np.testing.assert_array_equal(getattr(table, k), getattr(model, k), err_msg=f"{TABLE.name}: {k}")
    assert np.isfinite(table.effort).all() and (table.hi > table.lo).all()
