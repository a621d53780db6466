"""cmr-verdict end to end: every input checked before any physics runs, the battery run (and the
baseline's, when it is a policy), the identified gap placed, the worst episodes recorded, and the whole
report written into a temporary folder beside OUT and moved in at the end (a failure leaves nothing)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from cmr_deploy.core import checks, smoke
from cmr_deploy.core.errors import CmrError
from cmr_deploy.core.fileio import AtomicOutput, sha256_file, strict_json
from cmr_deploy.core.portable import portable_path
from cmr_deploy.study.verdict import compare, page
from cmr_deploy.study.verdict.battery import AXES, Plan, battery, clip_battery
from cmr_deploy.study.verdict.rule import FAIL, OPEN, PASS
from cmr_deploy.study.verdict.run import Runner, run_battery

SCHEMA = "cmr-verdict/1"
EXIT_WORSE = 1  # --baseline: a verdict or a margin got worse


@dataclass
class VerdictOptions:
    policy: Path
    out: Path
    contract: Path | None = None
    second_robot: Path | None = None
    quick: bool = False
    budget_min: float | None = None
    workers: int = Plan.workers  # the battery's (declared there once)
    seed: int = Plan.seed
    axes: tuple[str, ...] | None = None
    identified: Path | None = None
    baseline: Path | None = None
    baseline_contract: Path | None = None
    record: bool = True
    motion: Path | None = None  # a mimic policy's motion CSV, and its rate
    motion_fps: float | None = None


def _load_policy(path: Path, contract: Path | None, what: str):
    from cmr_deploy.core.frameworks.source import read_contract_file
    from cmr_deploy.policy.onnx import OnnxPolicy

    checks.input_file(what, path)
    table = read_contract_file(contract) if contract else None
    return OnnxPolicy(path, table, contract_source=contract and str(contract))


def _load_verdict(path: Path) -> dict:
    try:
        v = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise CmrError(f"--baseline {path}: not a cmr-verdict JSON ({type(e).__name__})") from None
    if not isinstance(v, dict) or v.get("schema") != SCHEMA or not isinstance(v.get("checks"), list):
        raise CmrError(f"--baseline {path}: expected a verdict.json with schema {SCHEMA!r}")
    return v


def _load_identified(path: Path) -> dict:
    try:
        axes = json.loads(path.read_text())["axes"]
        for x in axes.values():
            float(x["value"]), float(x["low"]), float(x["high"])
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise CmrError(f"--identified {path}: expected cmr-identify's identified.json with axes of value, low, "
                       f"high ({type(e).__name__}: {e})") from None
    return axes


def plan_for(o: VerdictOptions, echo) -> tuple[Plan, float | None]:
    plan = Plan.quick() if o.quick else Plan()
    plan = replace(plan, workers=o.workers, seed=o.seed)
    if o.budget_min is not None:
        checks.number("--budget-min", o.budget_min, 0.0, 24 * 60.0, lo_open=True)
        plan = replace(plan, budget_s=60.0 * o.budget_min)
    max_duration = None
    if smoke.active():
        echo(f"{smoke.ENV}: {smoke.SMOKE_EPISODES} episodes per level of {smoke.SMOKE_SECONDS:g} s (a smoke run: "
             "it measures nothing)")
        n = smoke.SMOKE_EPISODES
        plan = replace(plan, batch=n, cap=n, reference_episodes=n)
        max_duration = smoke.SMOKE_SECONDS
    return plan, max_duration


def run_verdict(o: VerdictOptions, echo=print) -> tuple[dict, int]:
    """(the verdict, the exit code: 0, or EXIT_WORSE when --baseline finds something worse)."""
    from cmr_deploy.evaluate.provenance import git_commit, robot_provenance, unpinned, versions
    from cmr_deploy.policy.commands import ranges_for

    checks.integer("--workers", o.workers, 1, 1024)
    checks.integer("--seed", o.seed, 0, 2**63 - 1)
    if o.out.exists():
        raise CmrError(f"-o {o.out}: exists; give a new folder")
    if o.axes is not None and not o.axes:
        raise CmrError(f"--axes: give a comma-separated list of {', '.join(AXES)}")
    plan, max_duration = plan_for(o, echo)
    policy = _load_policy(o.policy, o.contract, "--policy")
    if o.second_robot is not None:
        from cmr_deploy.sim.env import build_model
        from cmr_deploy.sim.terrain import make_terrain

        checks.input_file("--second-robot", o.second_robot)
        try:  # binds the contract's joints by name, or one line
            build_model(policy.contract, o.second_robot, make_terrain("flat"))
        except CmrError as e:
            raise CmrError(f"--second-robot: {e}") from None
    identified = _load_identified(o.identified) if o.identified else None
    base_verdict, base_policy = None, None
    if o.baseline is not None:
        checks.input_file("--baseline", o.baseline)
        if o.baseline.suffix.lower() == ".json":
            base_verdict = _load_verdict(o.baseline)
        else:
            base_policy = _load_policy(o.baseline, o.baseline_contract, "--baseline")
    elif o.baseline_contract is not None:
        raise CmrError("--baseline-contract needs --baseline POLICY")
    for line in unpinned():
        echo(f"warning: {line}: the verdict's episodes differ from a pinned install's", err=True)
    clip = policy.contract.motion is not None
    chosen = (clip_battery if clip else battery)(o.quick, o.second_robot is not None, o.axes)
    if clip and o.baseline is not None and base_policy is not None and base_policy.contract.motion is None:
        raise CmrError(f"--baseline {o.baseline}: a walker; the policy plays a motion clip: give another clip's policy")
    commands = ranges_for({}, [policy.contract])
    base_motion = (None, None)  # the baseline's motion file and rate: the policy's, where it reads one
    if clip:  # its clip, and the baseline's: one line before any run
        frames = _clip_frames(policy, o.motion, o.motion_fps)
        if base_policy is not None:
            if base_policy.contract.motion.source == "file":
                base_motion = (o.motion, o.motion_fps)
            _clip_frames(base_policy, *base_motion)
    elif o.motion is not None:
        raise CmrError(f"--motion {o.motion}: {o.policy.name} is not a motion-tracking policy")
    runner = Runner(o.policy, o.contract, o.second_robot, commands, plan, max_duration, (o.motion, o.motion_fps))
    echo(f"{o.policy.name}: {len(chosen)} checks, budget {plan.budget_s:.0f} s", err=True)
    result = run_battery(runner, chosen, echo=lambda m: echo(m, err=True))
    prov = {"versions": versions(), "git_commit": git_commit(), "unpinned": unpinned(), "smoke": smoke.active(),
            "robot": robot_provenance(None),
            "second_robot": robot_provenance(o.second_robot) if o.second_robot else None,
            "seed": plan.seed, "workers": plan.workers}
    v = _verdict(o.policy, o.contract, policy.contract, plan, result, prov)
    if clip:
        v["motion"] = clip_summary(frames, policy.contract.control_dt, plan, max_duration, o)
    if identified is not None:
        v["identified"] = placements(identified, v["checks"])
    code = 0
    if o.baseline is not None:
        if base_policy is not None:
            echo(f"the baseline {o.baseline.name}: the same battery", err=True)
            brunner = Runner(o.baseline, o.baseline_contract, o.second_robot, ranges_for({}, [base_policy.contract]),
                             plan, max_duration, base_motion)
            base_verdict = _verdict(o.baseline, o.baseline_contract, base_policy.contract, plan,
                                    run_battery(brunner, chosen, echo=lambda m: echo(m, err=True)), prov)
        found = compare.compare(v, base_verdict)
        worse = sum(1 for f in found if f["change"] == "worse")
        decided = sum(1 for f in found if f["change"] == "worse" and f["what"] in compare.DECIDED)
        v["baseline"] = {"name": base_verdict["policy"]["name"], "findings": found, "worse": worse,
                         "better": sum(1 for f in found if f["change"] == "better"), "worse_decided": decided,
                         "level_comparisons": compare.level_comparisons(v, base_verdict)}
        code = EXIT_WORSE if decided else 0
    _write(o, v, runner, chosen, base_verdict if base_policy is not None else None)
    return v, code


def _clip_frames(policy, motion: Path | None, fps: float | None) -> int:
    """A motion policy's clip's frames (its model's, or its motion file's); one line for a missing or
    unwanted motion file."""
    from cmr_deploy.policy.motion_file import clip_for

    return clip_for(policy.session, policy.contract, str(policy.path), motion, fps).frames


def clip_summary(frames: int, dt: float, plan: Plan, max_duration: float | None, o: VerdictOptions) -> dict:
    """What a motion policy's episodes of a `frames`-frame clip (control step `dt`) played, and what their
    tracking error is."""
    seconds = min(plan.duration, max_duration or plan.duration, frames * dt)
    return {"clip_frames": frames, "clip_s": round(frames * dt, 3), "played_s": seconds,
            "motion_file": portable_path(o.motion) if o.motion else None,
            "tracking_error": "the clip's joint error: mean |q - q_ref| over its joints and steps, rad (in the "
                              "levels' tracking_error_lin field)"}


def _verdict(path: Path, contract_path, contract, plan: Plan, result: dict, prov: dict) -> dict:
    counts = {k: sum(1 for c in result["checks"] if c["verdict"] == k) for k in (PASS, FAIL, OPEN)}
    return {"schema": SCHEMA,
            "policy": {"name": path.stem, "file": portable_path(path), "sha256": sha256_file(path),
                       "contract": portable_path(contract_path) if contract_path else "the ONNX metadata"},
            "summary": {**counts, "checks": len(result["checks"])}, "plan": asdict(plan),
            "rules": page.rules_text(asdict(plan)), "contract": page.contract_summary(contract),
            **result, "provenance": prov}


def placements(identified: dict, checks_: list[dict]) -> list[dict]:
    """Each identified axis the battery searched, placed on its margin (study.gap.place)."""
    from cmr_deploy.study.gap import place

    rows = []
    for axis, value in sorted(identified.items()):
        sides = {c["side"]: c for c in checks_ if c["kind"] == "axis" and c["axis"] == axis}
        if not sides:
            continue
        m = tuple(_reach(sides.get(side), axis) for side in ("low", "high"))
        rows.append({"axis": axis, "margin": " / ".join("-" if x is None else f"{x:g}" for x in m),
                     "identified": f"{value['value']:.3g} ({value['low']:.3g} - {value['high']:.3g})",
                     "verdict": place(value, m, axis)})
    return rows


def _reach(check: dict | None, axis: str) -> float | None:
    """A side's margin as study.gap.place takes it: its last passing level, the neutral when none passes."""
    from cmr_deploy.study.report.envelope import NEUTRAL

    if check is None:
        return None
    reached = check["margin"]["passes_to"]
    return NEUTRAL[axis] if reached is None else reached


def _worst(c: dict) -> tuple[object, dict] | None:
    """The failed check's required level and its worst episode: the earliest fall, else the largest error."""
    lv = next((x for x in c["levels"] if x["level"] == c["required"]), None)
    if lv is None or not lv["episode_rows"]:
        return None
    fell = [r for r in lv["episode_rows"] if r.get("failed", r["fell"])]
    if fell:
        return lv["level"], min(fell, key=lambda r: r["episode_length"])
    return lv["level"], max(lv["episode_rows"], key=lambda r: r["tracking_error_lin"])


def _write(o: VerdictOptions, v: dict, runner: Runner, chosen: list, baseline: dict | None) -> None:
    from cmr_deploy.study.campaign import record_campaign

    with AtomicOutput(o.out, folder=True) as tmp:  # written beside, then renamed into place: all or nothing
        by_name = {c.name: c for c in chosen}
        jobs, recs = [], []
        for c in v["checks"]:
            w = _worst(c) if o.record and c["verdict"] == FAIL and "motion" not in v else None
            if w is None:
                continue
            level, row = w
            chk = by_name[c["name"]]
            jobs.append(runner.job(chk.settings[chk.levels.index(level)], row["episode"]))
            why = ("fell" if row["fell"] else "did not reach the goal" if c["kind"] == "forward"
                   else "drifted" if row.get("failed") else "largest error")
            recs.append({"tab": f"episodes/{len(recs):03d}", "check": c["name"], "episode": row["episode"], "why": why})
        if jobs:
            record_campaign(jobs, tmp / "worst.rrd", workers=runner.plan.workers)
            v["recordings"] = recs
        page.margins_figure(v["checks"], tmp / "margins.png")
        (tmp / "verdict.json").write_text(strict_json(v, indent=1, default=float))
        if baseline is not None:
            (tmp / "baseline.json").write_text(strict_json(baseline, indent=1, default=float))
        page.write_html(v, tmp)
