"""The robot model as an axis (issue 28): each policy on the project's G1 and on the reference G1 in
../shared (mjlab's, loaded as cmr-sim2sim --robot loads it), side by side: flat ground, noise case I,
16 x 20 s of random commands, seed 11.

    python tools/robot_models.py [--episodes 16] [--out results/envelope/robot_models.json]
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = ROOT.parent / "shared" / "reference" / "g1" / "g1.xml"
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"


def one(job):
    name, path, contract, robot, episodes = job
    from cmr_deploy.core import contract as C
    from cmr_deploy.evaluate.sim2sim import RunConfig, evaluate
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.env import EnvConfig
    from cmr_deploy.sim.noise import NoiseConfig

    pol = OnnxPolicy(path, C.load_toml(contract) if contract else None)
    cfg = RunConfig(episodes=episodes, duration=20.0, seed=11, terrain="flat", noise=NoiseConfig.from_case("I"))
    res = evaluate(pol, cfg, EnvConfig(robot=Path(robot)) if robot else None)
    eps = res["episodes"]
    return (
        name,
        "reference" if robot else "project",
        {
            "falls": sum(1 for e in eps if e["fall_rate"]),
            "n": len(eps),
            **{k: res["summary"][k]["mean"] for k in ("tracking_error_lin", "joint_power", "action_rate")},
        },
    )


def main() -> None:
    from cmr_deploy.core.fileio import atomic_write_json

    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "envelope" / "robot_models.json")
    a = ap.parse_args()
    if not REFERENCE.is_file():
        raise SystemExit(f"error: {REFERENCE} not found")
    pols = [
        (f"{m}_g1_29dof", str(ROOT / "export" / f"{m}_g1_29dof.onnx"), None) for m in ("cmr", "him", "lcp", "naive")
    ]
    if TEACHER.is_file():
        pols.insert(0, ("teacher_29", str(TEACHER), str(ROOT / "tests" / "fixtures" / "teacher_g1_29dof.toml")))
    jobs = [(n, p, c, r, a.episodes) for n, p, c in pols for r in (None, str(REFERENCE))]
    with ProcessPoolExecutor(2) as ex:
        rows = list(ex.map(one, jobs))
    table = {}
    for name, model, r in rows:
        table.setdefault(name, {})[model] = r
    print("| policy | model | falls | tracking_error_lin (m/s) | joint_power (W) | action_rate |")
    print("|---|---|---|---|---|---|")
    for name, by in table.items():
        for model, r in by.items():
            print(f"| {name} | {model} | {r['falls']}/{r['n']} | {r['tracking_error_lin']:.3f} | "
                  f"{r['joint_power']:.1f} | {r['action_rate']:.3f} |")  # fmt: skip
    atomic_write_json(a.out, {"episodes": a.episodes, "seed": 11, "results": table})


if __name__ == "__main__":
    main()
