"""The perceptive teacher's gates (checkpoints/README.md), against the blind teacher on the same episodes.

    python experiments/perceptive_teacher/gate_teacher.py POLICY.onnx|CHECKPOINT.pt [--gate A|B] [--seed 1] \
        [--episodes 16]

A checkpoint is exported first (to a temporary folder). Gate A: forward protocol, noise case I,
stairs_up at difficulty 0.25: success >= 0.5; flat and uneven (difficulty 0.5) random commands under
case I: <= 1/16 falls. Gate B: forward, case I, success >= 0.75 on stairs_up and stairs_down at 0.5,
>= 0.5 on stepping_stones at 0.5; flat and uneven tracking_error_lin <= 1.1x the blind teacher's, no
falls. Prints a table and verdicts; writes experiments/perceptive_teacher/results/gate<G>_seed<S>.json.

The issue wrote gate A when the blind teacher scored about 0 on stairs_up at 0.25; under today's
terrain protocol (4 m goal, spawn variation) it scores 0.6-0.8 there and about 0 at 0.5. So every
gated forward setting is also compared with the teacher on the same episodes (success difference
+- its standard error), and gate A reports stairs_up at 0.5 beside it (not gated).
"""

from __future__ import annotations

import argparse
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from cmr_deploy.core.fileio import atomic_write_json
from cmr_deploy.core.robot_file import TEACHER_CONTRACT

ROOT = Path(__file__).resolve().parents[2]
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = TEACHER_CONTRACT
# gate -> [(terrain, difficulty, commands, least success or None)]; random-command settings check falls
GATES = {
    "A": [
        ("stairs_up", 0.25, "forward", 0.5),
        ("stairs_up", 0.5, "forward", -1.0),  # -1: reported, not gated
        ("flat", 0.5, "random", None),
        ("uneven", 0.5, "random", None),
    ],
    "B": [
        ("stairs_up", 0.5, "forward", 0.75),
        ("stairs_down", 0.5, "forward", 0.75),
        ("stepping_stones", 0.5, "forward", 0.5),
        ("flat", 0.5, "random", None),
        ("uneven", 0.5, "random", None),
    ],
}


def run(job: tuple) -> tuple[str, str, dict]:
    name, path, contract, terrain, difficulty, mode, episodes, seed = job
    from cmr_deploy.core import contract as C
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.noise import NoiseConfig

    pol = OnnxPolicy(path, C.load_toml(contract) if contract else None)
    cfg = RunConfig(
        episodes=episodes, duration=20.0, seed=seed, terrain=terrain, difficulty=difficulty, mode=mode,
        noise=NoiseConfig.from_case("I"),
    )
    res = evaluate(pol, cfg)
    eps = res["episodes"]
    return (
        name,
        f"{terrain}/{difficulty}/{mode}",
        {
            "falls": int(sum(e["fall_rate"] for e in eps)),
            "success": sum(e["success"] for e in eps) / len(eps),
            "tracking_error_lin": res["summary"]["tracking_error_lin"]["mean"],
            "progress": res["summary"]["progress"]["mean"],
        },
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", type=Path)
    ap.add_argument("--gate", choices=sorted(GATES), default="A")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.policy
        if path.suffix == ".pt":
            from cmr_deploy.learn.export import export_checkpoint

            path = export_checkpoint(path, Path(tmp) / "candidate.onnx").path
        settings = GATES[args.gate]
        jobs = [
            (name, str(p), c, t, d, m, args.episodes, args.seed)
            for name, p, c in (("teacher", TEACHER, str(TEACHER_TOML)), ("candidate", path, None))
            for t, d, m, _ in settings
        ]
        with ProcessPoolExecutor(args.workers) as ex:
            rows = list(ex.map(run, jobs))
    res: dict[str, dict] = {}
    for name, key, r in rows:
        res.setdefault(name, {})[key] = r
    n = args.episodes
    print(
        f"| policy | setting | falls / {n} | success | progress (m) | tracking_error_lin |\n|---|---|---|---|---|---|"
    )
    for name, by in res.items():
        for key, r in by.items():
            print(
                f"| {name} | {key} | {r['falls']} | {r['success']:.2f} | {r['progress']:.2f} | "
                f"{r['tracking_error_lin']:.3f} |"
            )
    verdicts, c, t = [], res["candidate"], res["teacher"]
    for terrain, d, mode, least in settings:
        key = f"{terrain}/{d}/{mode}"
        if least is not None:
            p, q = c[key]["success"], t[key]["success"]
            se = ((p * (1 - p) + q * (1 - q)) / n) ** 0.5  # of the difference of two success rates
            ok = p >= least
            verdicts.append(
                f"{key}: success {p:.2f} (>= {least}; teacher {q:.2f}, difference {p - q:+.2f} +- {se:.2f})"
                if least >= 0
                else f"{key}: success {p:.2f} (not gated; teacher {q:.2f}, difference {p - q:+.2f} +- {se:.2f})"
            )
        elif args.gate == "A":
            ok = c[key]["falls"] <= 1
            verdicts.append(f"{key}: falls {c[key]['falls']}/{n} (<= 1; teacher {t[key]['falls']})")
        else:
            ratio = c[key]["tracking_error_lin"] / t[key]["tracking_error_lin"]
            ok = c[key]["falls"] == 0 and ratio <= 1.1
            verdicts.append(f"{key}: falls {c[key]['falls']}/{n} (0), tracking {ratio:.2f}x teacher (<= 1.1)")
        if least is None or least >= 0:
            verdicts[-1] += " -> " + ("PASS" if ok else "FAIL")
    print("\n" + "\n".join(verdicts))
    gated = [v for v in verdicts if "not gated" not in v]
    print(f"gate {args.gate}: {'PASS' if all(v.endswith('PASS') for v in gated) else 'FAIL'}")
    atomic_write_json(
        ROOT / "experiments" / "perceptive_teacher" / "results" / f"gate{args.gate}_seed{args.seed}.json",
        {"policy": args.policy.name, "episodes": n, "seed": args.seed, "results": res, "verdicts": verdicts},
    )


if __name__ == "__main__":
    main()
