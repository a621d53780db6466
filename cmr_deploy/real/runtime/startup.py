"""Before the first frame: the first signed LowState, the robot's variant (by its mode_machine) and its
IMU's sign, or the one-line reason no robot can be driven (no LowState at all, a foreign writer, unsigned
frames, a variant the contract does not fit, gravity pointing up)."""

from __future__ import annotations

import time

import numpy as np

from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.g1 import G1_MOTORS
from cmr_deploy.real.dds import wire
from cmr_deploy.real.runtime.config import DeployConfig
from cmr_deploy.real.runtime.state import gravity_of


def first_state(states, cfg: DeployConfig, stats: dict) -> tuple[np.ndarray, float]:
    """The first LowState with a valid CRC and its receipt time, within wait_s; else the one line why."""
    refused: list[tuple[int, int, int]] = []  # (crc, tick, mode_machine) of each frame refused
    t_end = time.monotonic() + cfg.wait_s
    while time.monotonic() < t_end:
        got = states.take()
        if got is not None:
            rec, t = got
            if wire.crc_ok(rec):
                return rec, t
            stats["crc_bad"] += 1
            refused.append((int(rec["crc"]), int(rec["tick"]), int(rec["mode_machine"])))
            continue
        time.sleep(0.001)
    raise CmrError(unsigned_frames(refused, cfg) if refused else no_state(states, cfg))


def variant(mm: int, cfg: DeployConfig, driven: list[str]):
    """The robot's variant by its mode_machine (core.g1_variants), or a one-line refusal: a deprecated or
    unknown one (--mode-machine N accepts an unknown N as 29 motors, none locked), or one that lacks or
    locks a joint in `driven`. Its absent and locked motors get kp = kd = 0 from then on."""
    from cmr_deploy.core.g1_variants import DEPRECATED, VARIANTS, unknown

    v = VARIANTS.get(mm)
    if v is None and mm in DEPRECATED:
        raise CmrError(f"mode_machine {mm}: the vendor's deprecated {DEPRECATED[mm]}: refusing to arm")
    if v is None and mm != cfg.mode_machine:
        known = ", ".join(map(str, VARIANTS))
        raise CmrError(f"mode_machine {mm} is not in the vendor's table of G1 variants ({known}): refusing to "
                       f"arm (--mode-machine {mm} accepts it as 29 motors, none locked)")
    v = v or unknown(mm)
    bad = [j for j in driven if j in v.unusable()]
    if bad:
        how = "locks" if bad[0] in v.locked else "has no"
        raise CmrError(f"{v.name} (mode_machine {mm}) {how} {bad[0]}, which the contract drives"
                       f"{f' (and {len(bad) - 1} more)' if len(bad) > 1 else ''}: refusing to arm; no stiff "
                       "frame was sent")
    return v


def present_motors(v) -> np.ndarray:
    """The motors whose report is read (health, stillness): the variant's."""
    return ~np.isin(G1_MOTORS, v.absent)


def check_gravity(rec: np.ndarray) -> None:
    """Refuse to arm when the first LowState's projected gravity points up or is not unit."""
    g = gravity_of(rec["imu_state"]["quaternion"])
    if not np.isfinite(g).all() or abs(np.linalg.norm(g) - 1.0) > 1e-3 or g[2] > 0.0:
        raise CmrError(f"first LowState: projected gravity {np.round(g, 3).tolist()} points up or is not unit "
                       "(IMU quaternion order or sign wrong): refusing to arm")


def no_state(states, cfg: DeployConfig) -> str:
    """Why no LowState came, in one line: a writer of rt/lowstate that discovery saw but could not match
    (its types are not the G1's as Cyclone DDS 0.10 declares them), else none at all; both name the DDS
    versions."""
    from cmr_deploy.real.dds.endpoints import ROBOT_DDS, dds_version

    where = f"interface {cfg.interface}, domain {cfg.domain}"
    foreign = states.unmatched()
    if foreign:
        return (f"a writer of rt/lowstate on {where} does not match (type {foreign[0]}, other type information "
                f"than the G1's): cmr-deploy runs {dds_version()} with the G1's types as {ROBOT_DDS} declares "
                "them; a peer whose types differ (unitree_sdk2py on Cyclone 0.11 or later writes uint8 as TK_UINT8) "
                "cannot be matched")
    return (f"no LowState from a robot on {where} within {cfg.wait_s:g} s (is the robot on, the interface right, "
            f"the domain its? cmr-deploy runs {dds_version()}; the G1 runs {ROBOT_DDS})")


def unsigned_frames(frames: list[tuple[int, int, int]], cfg: DeployConfig) -> str:
    """What arrived instead of a robot's LowState, in one line: frames whose CRC is wrong, how many were
    unsigned (CRC 0), with the tick stuck and mode_machine 0, as unitree_mujoco's bridge sends them."""
    n = len(frames)
    zero_crc = sum(c == 0 for c, _, _ in frames)
    ticks = {t for _, t, _ in frames}
    machines = sorted({m for _, _, m in frames})
    what = (f"{n} LowState on interface {cfg.interface}, domain {cfg.domain} within {cfg.wait_s:g} s, none with a "
            f"valid CRC ({zero_crc} with CRC 0; tick {'stuck at ' + str(min(ticks)) if len(ticks) == 1 else 'moving'}; "
            f"mode_machine {', '.join(map(str, machines))})")
    if zero_crc == n and ticks == {0} and machines == [0]:
        return (what + ": a simulator that does not sign its frames (unitree_mujoco's bridge sends CRC 0, tick 0 "
                "and mode_machine 0), not a robot; cmr-deploy drives only a robot whose LowState is signed and "
                "ticking (rehearse with cmr-robot-sim)")
    return what + ": corrupted or foreign frames; cmr-deploy drives only a robot whose LowState is signed"
