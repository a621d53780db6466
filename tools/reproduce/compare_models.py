"""The two G1 models side by side (issue 28's robot-model axis): what differs between the project's
MJCF and another G1 MJCF (default: the reference one in ../shared), joint by joint and body by body,
as each is built for a policy contract (actuators, armature and effort limits added where a file lacks
them, as cmr-sim2sim builds it).

    python tools/reproduce/compare_models.py [--robot ../shared/reference/g1/g1.xml] [--policy P.onnx [--contract C]]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def describe(path: Path, contract) -> dict:
    import mujoco

    from cmr_deploy.sim.env import build_model
    from cmr_deploy.sim.terrain import make_terrain

    m, notes = build_model(contract, path, make_terrain("flat"))
    joints = contract.joint_names
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints]
    dof = [m.jnt_dofadr[j] for j in jid]
    bodies = {m.body(b).name: float(m.body_mass[b]) for b in range(1, m.nbody)}
    col = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0 and (m.geom_contype[g] or m.geom_conaffinity[g])]
    return {
        "mass": float(sum(bodies.values())),
        "bodies": bodies,
        "armature": m.dof_armature[dof],
        "damping": m.dof_damping[dof],
        "frictionloss": m.dof_frictionloss[dof],
        "range": m.jnt_range[jid],
        "collision_geoms": len(col),
        "collision_types": sorted({int(m.geom_type[g]) for g in col}),
        "friction": sorted({tuple(float(x) for x in np.round(m.geom_friction[g], 3)) for g in col}),
        "timestep": float(m.opt.timestep),
        "integrator": mujoco.mjtIntegrator(m.opt.integrator).name.removeprefix("mjINT_"),
        "notes": notes,
    }


def main() -> None:
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.mjcf import DEFAULT_ROBOT

    ap = argparse.ArgumentParser()
    ap.add_argument("--robot", type=Path, default=ROOT.parent / "shared" / "reference" / "g1" / "g1.xml")
    ap.add_argument("--policy", type=Path, default=ROOT / "export" / "cmr_g1_29dof.onnx", help="whose contract")
    ap.add_argument("--contract", type=Path, help="a contract for it (TOML, deploy.yaml, ...)")
    a = ap.parse_args()
    c = OnnxPolicy(a.policy, read_contract_file(a.contract) if a.contract else None).contract
    ours, theirs = describe(DEFAULT_ROBOT, c), describe(a.robot, c)
    print(f"| | project ({DEFAULT_ROBOT.name}) | {a.robot.name} |\n|---|---|---|")
    print(f"| total mass (kg) | {ours['mass']:.2f} | {theirs['mass']:.2f} |")
    print(f"| integrator, timestep (s) | {ours['integrator']}, {ours['timestep']:g} | {theirs['integrator']}, "
          f"{theirs['timestep']:g} |")
    print(f"| collision geoms (types) | {ours['collision_geoms']} {ours['collision_types']} | "
          f"{theirs['collision_geoms']} {theirs['collision_types']} |")
    print(f"| geom friction | {ours['friction']} | {theirs['friction']} |")
    for k in ("armature", "damping", "frictionloss"):
        d = np.abs(ours[k] - theirs[k])
        worst = int(np.argmax(d))
        print(f"| {k}: joints differing, largest | {int((d > 1e-9).sum())} of {len(d)}, {c.joint_names[worst]} "
              f"{ours[k][worst]:.4g} | {theirs[k][worst]:.4g} |")
    dr = np.abs(ours["range"] - theirs["range"]).max(axis=1)
    print(f"| joint ranges differing (> 1e-3 rad) | {int((dr > 1e-3).sum())} of {len(dr)} | |")
    common = set(ours["bodies"]) & set(theirs["bodies"])
    diffs = sorted(((abs(ours["bodies"][b] - theirs["bodies"][b]), b) for b in common), reverse=True)[:5]
    for d, b in diffs:
        if d > 1e-6:
            print(f"| mass of {b} (kg) | {ours['bodies'][b]:.3f} | {theirs['bodies'][b]:.3f} |")
    for n in theirs["notes"]:
        print(f"note ({a.robot.name}): {n.split(': ', 1)[-1]}")


if __name__ == "__main__":
    main()
