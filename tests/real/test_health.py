"""`health`'s thresholds (the robot's own report, arming) on hand-made records; the same faults on the wire:
tests/real/rehearsals/test_health_alarms.py."""

from __future__ import annotations

import numpy as np

from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime import health

KNEE = G1_MOTORS.index("left_knee_joint")


def _record(**motor) -> np.ndarray:
    s = wire.new_state()
    s["imu_state"]["quaternion"] = (1.0, 0.0, 0.0, 0.0)
    s["motor_state"]["temperature"][:29] = 40
    for k, v in motor.items():
        s["motor_state"][k][KNEE] = v
    return s


def test_thresholds_on_records():
    assert health.alarm(_record()) is None
    assert "at 90 C >= 90 C" in health.alarm(_record(temperature=(40, 90)))
    assert health.alarm(_record(temperature=(89, 40))) is None
    assert "0x208 (transient undervoltage, winding overheating)" in health.alarm(_record(motorstate=0x208))
    assert "20.5 rad/s > 20 rad/s" in health.alarm(_record(dq=-20.5))  # the knee's URDF limit
    assert health.alarm(_record(dq=19.9)) is None
    spin = _record()
    spin["imu_state"]["gyroscope"] = (0.0, 0.0, 10.5)
    assert "10.5 rad/s > 10 rad/s" in health.alarm(spin)
    absent = np.ones(29, bool)
    absent[KNEE] = False
    assert health.alarm(_record(motorstate=0x1), present=absent) is None  # an absent motor's report is not read
    assert health.arm_refusal(_record(), tilt=0.1) is None
    assert "not upright: tilt 0.50 rad" in health.arm_refusal(_record(), tilt=0.5)
    assert "moving: joint left_knee_joint at 1.50 rad/s" in health.arm_refusal(_record(dq=1.5), tilt=0.0)
