"""The Unitree G1's motor table: Unitree SDK motor index -> joint name (the order of `motor_cmd` and
`motor_state` in unitree_hg's LowCmd_ and LowState_, and of the frameworks' `joint_sdk_names`).

0-11 legs (left, then right: hip pitch, roll, yaw, knee, ankle pitch, roll), 12-14 waist (yaw, roll,
pitch), 15-21 left arm, 22-28 right arm (shoulder pitch, roll, yaw, elbow, wrist roll, pitch, yaw).
The names are the joint names of the G1 MJCF (the project's and Unitree's): joints are bound by name.
"""

from __future__ import annotations

_LEG = ("hip_pitch", "hip_roll", "hip_yaw", "knee", "ankle_pitch", "ankle_roll")
_ARM = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")

G1_MOTORS: tuple[str, ...] = (
    *(f"left_{j}_joint" for j in _LEG),
    *(f"right_{j}_joint" for j in _LEG),
    "waist_yaw_joint",
    "waist_roll_joint",
    "waist_pitch_joint",
    *(f"left_{j}_joint" for j in _ARM),
    *(f"right_{j}_joint" for j in _ARM),
)
G1_LEGS = G1_MOTORS[:12]  # the 12-DOF policies' joints (unitree_rl_gym), in motor order
MOTOR_INDEX = {name: i for i, name in enumerate(G1_MOTORS)}

# How the robot holds motors a policy does not drive (a 12-DOF policy's waist and arms): PD at the
# locked angle with unitree_rl_gym deploy_real's gains (kps / kds for the legs, arm_waist_kps / kds),
# per motor in motor order; N m/rad and N m s/rad. cmr-deploy sends them; the simulator uses them when
# `--perturb locked_hold_scale` holds locked joints by PD instead of welding them.
HOLD_KP: tuple[float, ...] = (100.0, 100, 100, 150, 40, 40) * 2 + (300.0,) * 3 + (100.0, 100, 50, 50, 20, 20, 20) * 2
HOLD_KD: tuple[float, ...] = (2.0, 2, 2, 4, 2, 2) * 2 + (3.0,) * 3 + (2.0, 2, 2, 2, 1, 1, 1) * 2

# The pose a G1 hangs in on its gantry and the emulator spawns in (rad; every other joint 0): what
# `cmr-deploy --excite` holds and excites around.
STAND: dict[str, float] = {"hip_pitch": -0.1, "knee": 0.3, "ankle_pitch": -0.2}


def stand_pose() -> list[float]:
    """STAND per motor, motor order (rad)."""
    return [next((v for k, v in STAND.items() if f"_{k}_" in j), 0.0) for j in G1_MOTORS]
