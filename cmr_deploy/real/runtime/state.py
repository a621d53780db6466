"""A LowState as the observation's term values: the same names and frames `sim.env.G1Env.sense` gives the
one observation builder (`policy.observation.ObservationBuilder`), so the robot and cmr-sim2sim build
a policy's input with one implementation.

Frames and units: imu quaternion (w, x, y, z) pelvis to world; base_ang_vel = the gyroscope (rad/s,
pelvis frame); projected_gravity = R^T (0, 0, -1) (pelvis frame, unit); dof_pos = q - default (rad),
dof_vel = dq (rad/s), joints bound by name to motor indices (`core.g1`).
"""

from __future__ import annotations

import numpy as np

from cmr_deploy.core.contract import MOTION_TERMS, PolicyContract
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import MOTOR_INDEX
from cmr_deploy.policy.observation import height_map_values

MEASURED = {"command", "command_lin_vel", "command_ang_vel", "base_ang_vel", "projected_gravity", "dof_pos",
            "dof_vel", "last_action", "sin_phase", "cos_phase", "history"}
FLAT = "flat"  # the height-map source that assumes flat ground under a pelvis at a fixed height
TOPIC = "topic"  # the height map from rt/heightmap (wire.HeightMapMsg), as a mapping stack publishes it


def motor_indices(names: list[str], where: str) -> np.ndarray:
    """Each joint's SDK motor index, by name (one line for a joint the G1 has no motor for)."""
    missing = [n for n in names if n not in MOTOR_INDEX]
    if missing:
        raise CmrError(f"{where}: joint '{missing[0]}' is not one of the G1's motors")
    return np.array([MOTOR_INDEX[n] for n in names])


def check_sources(contract: PolicyContract, height_map: str | None) -> None:
    """Every term the policy reads has a source on the robot, or a one-line refusal naming it."""
    names = {t.name for t in contract.terms} | {t.name for t in (contract.history.terms if contract.history else [])}
    if "motion_anchor_pos_b" in names:
        raise CmrError("contract term 'motion_anchor_pos_b': the robot does not measure its anchor's position (no "
                       "state estimator here); export the policy without state estimation (BeyondMimic's "
                       "Wo-State-Estimation task, 154 wide)")
    if "base_lin_vel" in names:
        raise CmrError("contract term 'base_lin_vel': the robot does not measure the base's linear velocity "
                       "(no estimator here); this policy cannot run on the robot")
    if "height_map" in names and height_map is None:
        raise CmrError("contract term 'height_map': give its source, --height-map topic (rt/heightmap, "
                       "from a mapping stack or the emulator) or flat[:PELVIS_HEIGHT] (flat ground)")
    clip = set(MOTION_TERMS) if contract.motion is not None else set()  # a clip's reference (`fsm.clip.ClipSource`)
    unknown = sorted(names - MEASURED - clip - {"height_map"})
    if unknown:
        raise CmrError(f"contract term '{unknown[0]}': no source on the robot")


def gravity_of(quat_wxyz: np.ndarray) -> np.ndarray:
    """R^T (0, 0, -1) for the pelvis-to-world rotation R of a (w, x, y, z) quaternion."""
    w, x, y, z = (float(v) for v in quat_wxyz)
    n = (w * w + x * x + y * y + z * z) ** 0.5 or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    # third row of R (world z in pelvis coordinates), negated
    return -np.array([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


class StateSource:
    """The term values of the newest LowState for one contract (batch of one, as the builder takes)."""

    def __init__(self, contract: PolicyContract, height_map: str | None, pelvis_height: float):
        check_sources(contract, height_map)
        self.obs_motors = motor_indices(contract.obs_joints, "contract obs_joints")
        index = {n: i for i, n in enumerate(contract.joint_names)}
        self.default_obs = np.asarray(contract.default_pos)[[index[n] for n in contract.obs_joints]]
        self.hm = hm = contract.height_map
        self.map = None
        if hm is not None and height_map == FLAT:  # flat ground: the pelvis height above it in every cell
            self.map = height_map_values(np.full((1, hm.rows * hm.cols), pelvis_height), hm)

    def take_map(self, msg) -> str | None:
        """Use a height map from the topic (`wire.HeightMapMsg`); the reason it does not fit the contract's
        grid, or None."""
        hm = self.hm
        if msg.heights.shape != (hm.rows, hm.cols) or abs(msg.spacing - hm.spacing) > 1e-6:
            return (f"rt/heightmap: a {msg.heights.shape[0]} x {msg.heights.shape[1]} grid {msg.spacing:g} m apart, "
                    f"the contract's is {hm.rows} x {hm.cols}, {hm.spacing:g} m")
        self.map = height_map_values(msg.heights.reshape(1, -1), hm)
        return None

    def values(self, rec: np.ndarray, command: np.ndarray, last_action: np.ndarray, phase) -> dict:
        imu, ms = rec["imu_state"], rec["motor_state"]
        v = {
            "command": command[None],
            "command_lin_vel": command[None, :2],
            "command_ang_vel": command[None, 2:3],
            "base_ang_vel": np.asarray(imu["gyroscope"], float)[None],
            "projected_gravity": gravity_of(imu["quaternion"])[None],
            "dof_pos": (ms["q"][self.obs_motors] - self.default_obs)[None],
            "dof_vel": np.asarray(ms["dq"][self.obs_motors], float)[None],
            "last_action": last_action[None],
        }
        if phase is not None:
            v["sin_phase"], v["cos_phase"] = phase
        if self.hm is not None:
            v["height_map"] = self.map
        return v
