"""Why no robot could be driven, in one line: no LowState at all, a foreign writer, or unsigned frames."""

from __future__ import annotations

from cmr_deploy.real.runtime.config import DeployConfig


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
                "cannot be matched")  # fmt: skip
    return (f"no LowState from a robot on {where} within {cfg.wait_s:g} s (is the robot on, the interface right, "
            f"the domain its? cmr-deploy runs {dds_version()}; the G1 runs {ROBOT_DDS})")  # fmt: skip


def unsigned_frames(frames: list[tuple[int, int, int]], cfg: DeployConfig) -> str:
    """What arrived instead of a robot's LowState, in one line: frames whose CRC is wrong, how many were
    unsigned (CRC 0), with the tick stuck and mode_machine 0, as unitree_mujoco's bridge sends them."""
    n = len(frames)
    zero_crc = sum(c == 0 for c, _, _ in frames)
    ticks = {t for _, t, _ in frames}
    machines = sorted({m for _, _, m in frames})
    what = (f"{n} LowState on interface {cfg.interface}, domain {cfg.domain} within {cfg.wait_s:g} s, none with a "
            f"valid CRC ({zero_crc} with CRC 0; tick {'stuck at ' + str(min(ticks)) if len(ticks) == 1 else 'moving'}; "
            f"mode_machine {', '.join(map(str, machines))})")  # fmt: skip
    if zero_crc == n and ticks == {0} and machines == [0]:
        return (what + ": a simulator that does not sign its frames (unitree_mujoco's bridge sends CRC 0, tick 0 "
                "and mode_machine 0), not a robot; cmr-deploy drives only a robot whose LowState is signed and "
                "ticking (rehearse with cmr-robot-sim)")  # fmt: skip
    return what + ": corrupted or foreign frames; cmr-deploy drives only a robot whose LowState is signed"
