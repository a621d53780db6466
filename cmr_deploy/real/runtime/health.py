"""The robot's own health report, read from every LowState: the reasons to latch damping, each one line.

Thresholds and their sources:
- motor temperature: either of a motor's two sensors (`temperature`, degrees C) at or above TEMP_MAX_C = 90,
  where the G1 deploy of NVlabs' GR00T-WholeBodyControl raises its high-temperature warning (and G1
  owners report the robot's own "High Temperature" warning);
- motor error bits: any bit of `motorstate` set. The vendor's G1 developer documentation ("common
  mistakes and definitions") lists each bit as a fault: overcurrent 0x1, over- and undervoltage 0x2-0x8,
  overheating of chip, MOS, shell and winding 0x10-0x200, encoder errors 0x400-0x1000, calibration data
  0x2000, abnormal reset 0x4000, motor locked 0x8000; a motor's low voltage arrives here as its
  undervoltage bit (no numeric floor for `vol` is published, so none is invented);
- joint speed: |dq| above the joint's velocity limit in the vendor's URDF (unitree_ros g1_description
  g1_29dof.urdf: hips and waist yaw 32 rad/s, knees 20, ankles, waist roll and pitch 30, shoulders,
  elbows and wrist roll 37, wrist pitch and yaw 22);
- gyro rate: |omega| of the pelvis IMU above GYRO_MAX = 10 rad/s, beyond what a walking or pushed G1
  turns at and well inside a MEMS gyroscope's usual +-2000 deg/s (34.9 rad/s) range: a fall or an impact.
Arming needs an upright, still robot: tilt at most ARM_TILT, gyro at most ARM_GYRO, every joint at most
ARM_JOINT_SPEED (`arm_refusal`).
"""

from __future__ import annotations

import numpy as np

from cmr_deploy.core.g1 import G1_MOTORS

TEMP_MAX_C = 90
GYRO_MAX = 10.0  # rad/s
ARM_TILT = 0.35  # rad (20 deg) between the pelvis z axis and up
ARM_GYRO = 0.5  # rad/s
ARM_JOINT_SPEED = 1.0  # rad/s
MOTOR_BITS = {0x1: "overcurrent", 0x2: "transient overvoltage", 0x4: "sustained overvoltage",
              0x8: "transient undervoltage", 0x10: "chip overheating", 0x20: "MOS overheating",
              0x40: "MOS temperature anomaly", 0x80: "shell overheating", 0x100: "shell temperature anomaly",
              0x200: "winding overheating", 0x400: "rotor encoder 1 error", 0x800: "rotor encoder 2 error",
              0x1000: "output encoder error", 0x2000: "calibration/BOOT data error", 0x4000: "abnormal reset",
              0x8000: "motor locked"}
_URDF_SPEED = {"hip": 32.0, "knee": 20.0, "ankle": 30.0, "waist_yaw": 32.0, "waist_roll": 30.0, "waist_pitch": 30.0,
               "shoulder": 37.0, "elbow": 37.0, "wrist_roll": 37.0, "wrist_pitch": 22.0, "wrist_yaw": 22.0}


def _speed_limit(joint: str) -> float:
    return next(v for k, v in _URDF_SPEED.items() if k in joint)


SPEED_LIMITS = np.array([_speed_limit(j) for j in G1_MOTORS])  # rad/s per motor, motor order


def bits_text(bits: int) -> str:
    """A motorstate value's set bits in the vendor's words."""
    named = [w for b, w in MOTOR_BITS.items() if bits & b]
    return ", ".join(named) or f"unknown bits 0x{bits:x}"


def alarm(rec: np.ndarray, present: np.ndarray | None = None) -> str | None:
    """The first health alarm of a LowState record, as one line (None: healthy). `present`: the motors
    to watch (motor-order mask; default all the G1's), so an absent motor's zeros raise nothing."""
    n = len(G1_MOTORS)
    ms = rec["motor_state"]
    watch = np.ones(n, bool) if present is None else present
    temp = np.max(ms["temperature"][:n], axis=1)
    hot = np.flatnonzero(watch & (temp >= TEMP_MAX_C))
    if hot.size:
        i = int(hot[0])
        return f"health: motor {G1_MOTORS[i]} at {int(temp[i])} C >= {TEMP_MAX_C} C"
    err = np.flatnonzero(watch & (ms["motorstate"][:n] != 0))
    if err.size:
        i = int(err[0])
        bits = int(ms["motorstate"][i])
        return f"health: motor {G1_MOTORS[i]} reports 0x{bits:x} ({bits_text(bits)})"
    fast = np.flatnonzero(watch & (np.abs(ms["dq"][:n]) > SPEED_LIMITS))
    if fast.size:
        i = int(fast[0])
        return f"health: joint {G1_MOTORS[i]} at {abs(float(ms['dq'][i])):.1f} rad/s > {SPEED_LIMITS[i]:g} rad/s"
    w = float(np.linalg.norm(rec["imu_state"]["gyroscope"]))
    if not np.isfinite(w) or w > GYRO_MAX:
        return f"health: pelvis turning at {w:.1f} rad/s > {GYRO_MAX:g} rad/s"
    return None


def arm_refusal(rec: np.ndarray, tilt: float, present: np.ndarray | None = None) -> str | None:
    """Why the robot may not be made stiff now (None: upright and still)."""
    n = len(G1_MOTORS)
    if tilt > ARM_TILT:
        return f"not upright: tilt {tilt:.2f} rad > {ARM_TILT:g} rad (stand the robot up or hang it on its gantry)"
    w = float(np.linalg.norm(rec["imu_state"]["gyroscope"]))
    if w > ARM_GYRO:
        return f"moving: pelvis turning at {w:.2f} rad/s > {ARM_GYRO:g} rad/s"
    dq = np.abs(rec["motor_state"]["dq"][:n])
    if present is not None:
        dq = np.where(present, dq, 0.0)
    if dq.max() > ARM_JOINT_SPEED:
        i = int(np.argmax(dq))
        return f"moving: joint {G1_MOTORS[i]} at {dq[i]:.2f} rad/s > {ARM_JOINT_SPEED:g} rad/s"
    return None
