"""The students' observation contracts, derived from a teacher's: the paper's CMR observation and the
perceptive teacher's (the teacher's own plus the height map). Only training uses them; a trained
policy carries its contract in its export."""

from __future__ import annotations

import dataclasses

from cmr_deploy.core.contract import HeightMap, History, PolicyContract, Term


def cmr_observation(base: PolicyContract, history: int = 6, phase: bool = True) -> PolicyContract:
    """The paper's CMR observation on `base`'s joints, gains and timing.

    obs = [command 3, base_ang_vel 3, projected_gravity 3, dof_pos n, dof_vel n, height_map 15x15,
    last_action a, (sin_phase, cos_phase), history of the 64 proprioceptive values over `history`
    frames, newest first]. Scales as legged_gym's: angular velocity 0.25, joint velocity 0.05.
    The gait clock is kept when `phase` (a student distilled from a clocked teacher needs it).
    """
    proprio = [Term("base_ang_vel", 0.25), Term("projected_gravity"), Term("dof_pos"), Term("dof_vel", 0.05)]
    terms = [Term("command"), *proprio, Term("height_map"), Term("last_action")]
    if phase and base.phase is not None:
        terms += [Term("sin_phase"), Term("cos_phase")]
    terms.append(Term("history"))
    return _with_height_map(
        base,
        name=f"cmr-{base.name}" if base.name else "cmr",
        terms=terms,
        phase=base.phase if phase else None,
        history=History(length=history, terms=[dataclasses.replace(t) for t in proprio], layout="frame_major"),
    )


def perceptive_observation(base: PolicyContract) -> PolicyContract:
    """`base`'s observation with the 15 x 15 height map appended (the perceptive teacher's)."""
    return _with_height_map(
        base, name=f"perceptive-{base.name}" if base.name else "perceptive", terms=[*base.terms, Term("height_map")]
    )


def _with_height_map(base: PolicyContract, **fields) -> PolicyContract:
    """`base` with `fields`, the students' 15 x 15 map (0.1 m, offset 0.5 m, clip +-1 m) and the project's
    export names (input obs, output action, no latent, no recurrent state); validated."""
    c = dataclasses.replace(
        base,
        height_map=HeightMap(rows=15, cols=15, spacing=0.1, offset=0.5, clip=[-1.0, 1.0]),
        obs_input="obs",
        action_output="action",
        latent_output=None,
        recurrent=[],
        **fields,
    )
    c.validate()
    return c
