"""Acceptance figures of the shipped students against the teacher (checkpoints/README.md).

Runs cmr-sim2sim's evaluation, 16 episodes x 20 s of random commands (one run of `--seed`, default 0),
for the teacher and every export/<method>_g1_29dof.onnx present: flat and uneven terrain under noise
case I, and flat under cases III, IV, V. Writes checkpoints/acceptance.json (with the versions of the
libraries that decide the numbers, and the git commit) and prints markdown.

    python tools/reproduce/acceptance.py [--episodes 16] [--workers 2] [--seed 0] \
        [--policy METHOD=FILE.onnx ... --out FILE.json]

With --policy (repeatable) it checks those exports instead (a student trained elsewhere, METHOD one
of cmr, him, lcp, naive) and writes its JSON only where --out says.

Verdicts: every student on flat and uneven under case I (<= 1 fall; --dof 12: 0 falls; tracking_error_lin
<= 1.25x the teacher's), and CMR under case IV on flat (no more falls than the teacher). With --dof 12
also flat/I/held: the upper body held by PD as the robot holds it (locked_hold_scale 1; the teacher,
trained welded, falls there), 0 falls and tracking within 1.25x the teacher's welded flat/I.
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from cmr_deploy.core import smoke
from cmr_deploy.core.fileio import atomic_write_json
from cmr_deploy.core.robot_file import TEACHER_CONTRACT

ROOT = Path(__file__).resolve().parents[2]
TEACHER = ROOT.parent / "shared" / "teachers" / "ppo_g1_29dof.onnx"
TEACHER_TOML = TEACHER_CONTRACT
METHODS = ("cmr", "him", "lcp", "naive")
SETTINGS = [("flat", "I"), ("uneven", "I"), ("flat", "III"), ("flat", "IV"), ("flat", "V"), ("uneven", "IV")]
# --dof 12 also: flat, case I with the upper body held by PD as the robot holds it (locked_hold_scale 1)
HELD = ("flat", "I", "held")


def run_policy(job: tuple[str, str, str | None, int, int, list]) -> tuple[str, dict]:
    name, path, contract, episodes, seed, settings = job
    from cmr_deploy.core import contract as C
    from cmr_deploy.evaluate.episodes import evaluate
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.onnx import OnnxPolicy
    from cmr_deploy.sim.noise import NoiseConfig
    from cmr_deploy.sim.perturb import Perturbation

    pol = OnnxPolicy(path, C.load_toml(contract) if contract else None)
    out = {}
    for terrain, case, *held in settings:
        cfg = RunConfig(
            perturb=Perturbation(locked_hold_scale=1.0 if held else 0.0),
            episodes=episodes,
            duration=smoke.cap(20.0, smoke.SMOKE_SECONDS, "duration"),
            seed=seed,
            terrain=terrain,
            difficulty=0.5,
            noise=NoiseConfig.from_case(case),
        )
        res = evaluate(pol, cfg)
        out["/".join([terrain, case, *held])] = {
            "falls": int(sum(e["fall_rate"] for e in res["episodes"])),
            **{
                k: res["summary"][k]
                for k in (
                    "tracking_error_lin",
                    "tracking_error",
                    "joint_power",
                    "dof_vel",
                    "action_rate",
                    "action_smoothness",
                    "distance",
                    "episode_length",
                )
            },
        }
    return name, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--policy", action="append", default=[], metavar="METHOD=FILE", help="check this export instead")
    ap.add_argument("--out", type=Path, help="JSON results (default: checkpoints/acceptance.json without --policy)")
    ap.add_argument("--dof", type=int, choices=(29, 12), default=29,
                    help="12: unitree_rl_gym's LSTM teacher (exported by tools/reproduce/train_recipe_12dof.sh) "
                    "and the export/<method>_g1_12dof.onnx students; checkpoints/acceptance_12dof.json")
    args = ap.parse_args()
    args.episodes = smoke.cap(args.episodes, smoke.SMOKE_EPISODES, "--episodes", print)
    given = dict(p.split("=", 1) if "=" in p else ("", p) for p in args.policy)
    bad = [m for m in given if m not in METHODS]
    if bad:
        raise SystemExit(f"error: --policy METHOD=FILE: METHOD must be one of {', '.join(METHODS)}, found '{bad[0]}'")
    missing = [f for f in given.values() if not Path(f).is_file()]
    if missing:
        raise SystemExit(f"error: --policy: file not found: {missing[0]}")
    default_out = "acceptance.json" if args.dof == 29 else "acceptance_12dof.json"
    out = args.out or (None if given else ROOT / "checkpoints" / default_out)
    settings = SETTINGS if args.dof == 29 else [*SETTINGS, HELD]
    if args.dof == 29:
        jobs = [("teacher", str(TEACHER), str(TEACHER_TOML), args.episodes, args.seed, settings)]
    else:
        teacher12 = ROOT / "checkpoints" / "stages" / "urg_teacher_g1_12dof.onnx"
        if not teacher12.is_file():
            raise SystemExit(f"error: {teacher12} not found: bash tools/reproduce/train_recipe_12dof.sh exports it")
        jobs = [("teacher", str(teacher12), None, args.episodes, args.seed, settings)]
    for m in METHODS:
        p = Path(given[m]) if m in given else ROOT / "export" / f"{m}_g1_{args.dof}dof.onnx"
        if m in given or (not given and p.is_file()):
            jobs.append((m, str(p), None, args.episodes, args.seed, settings))
    with ProcessPoolExecutor(args.workers) as ex:
        results = dict(ex.map(run_policy, jobs))
    n = args.episodes
    lines = [
        f"| policy | setting | falls / {n} | tracking_error_lin (m/s) | joint_power (W) | action_rate | distance (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, res in results.items():
        for key, r in res.items():
            lines.append(
                f"| {name} | {key} | {r['falls']} | {r['tracking_error_lin']['mean']:.3f} +- "
                f"{r['tracking_error_lin']['std']:.3f} | {r['joint_power']['mean']:.1f} | "
                f"{r['action_rate']['mean']:.3f} | {r['distance']['mean']:.2f} |"
            )
    verdict = []
    t = results["teacher"]
    max_falls = 1 if args.dof == 29 else 0  # issue 29 asks the 12-DOF students for 0 falls in 16
    # (setting, the teacher's setting it is held to, how the line names that)
    checked = [("flat/I", "flat/I", "teacher"), ("uneven/I", "uneven/I", "teacher")]
    if args.dof == 12:  # on the robot's hold, against the teacher in its own (welded) setting
        checked.append(("/".join(HELD), "flat/I", "the teacher's welded flat/I"))
    for m in METHODS:
        if m not in results:
            continue
        c = results[m]
        for key, ref, against in checked:
            ratio = c[key]["tracking_error_lin"]["mean"] / t[ref]["tracking_error_lin"]["mean"]
            verdict.append(
                f"{key}: {m} falls {c[key]['falls']}/{n} (<= {max_falls}), tracking_error_lin {ratio:.2f}x {against} "
                f"(<= 1.25) -> {'PASS' if c[key]['falls'] <= max_falls and ratio <= 1.25 else 'FAIL'}"
            )
    if "cmr" in results:
        c, key = results["cmr"], "flat/IV"
        verdict.append(
            f"{key}: cmr falls {c[key]['falls']}/{n}, teacher {t[key]['falls']}/{n} -> "
            f"{'PASS' if c[key]['falls'] <= t[key]['falls'] else 'FAIL'}"
        )
    print("\n".join(lines + [""] + verdict))
    if out is not None:
        from cmr_deploy.evaluate.provenance import git_commit, versions

        # the versions decide the episodes (MuJoCo 4.1 and 4.2 step one policy differently)
        record = {"episodes": n, "seed": args.seed, "results": results, "verdict": verdict}
        atomic_write_json(out, {**record, "versions": versions(), "git_commit": git_commit()})


if __name__ == "__main__":
    main()
