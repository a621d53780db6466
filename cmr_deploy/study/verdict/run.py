"""The battery run in rounds within a budget: every undecided level of every check gets its next batch
of episodes in one campaign call (both cores busy), each level's decision updates its check's search,
and the rounds stop when every check is decided or the budget is spent.

Episodes are campaign jobs (study.campaign): a level's k-th episode is the same draw (terrain, commands,
noise, initial state) for every policy and every run, so two policies' verdicts compare paired episodes.
"""

from __future__ import annotations

import time
from pathlib import Path

from cmr_deploy.evaluate.run_config import RunConfig
from cmr_deploy.sim.noise import NoiseConfig
from cmr_deploy.study import campaign
from cmr_deploy.study.verdict import rule
from cmr_deploy.study.verdict.battery import STAND_DRIFT, Check, Plan, Setting
from cmr_deploy.study.verdict.search import Search


def _noise(label: str) -> NoiseConfig:
    return NoiseConfig() if label == "none" else NoiseConfig.from_case(label)


class Runner:
    """Episodes per setting, run on demand as campaign jobs, kept for every check that names the setting."""

    def __init__(self, policy: Path, contract: Path | None, second_robot: Path | None, commands, plan: Plan,
                 max_duration: float | None = None, motion: tuple[Path | None, float | None] = (None, None)):
        self.policy, self.contract, self.second_robot = policy, contract, second_robot
        self.motion = motion  # a mimic policy's motion CSV and its rate
        self.commands, self.plan, self.max_duration = commands, plan, max_duration
        self.rows: dict[Setting, list[dict]] = {}
        self.sim_s = 0.0  # simulated seconds run
        self.wall_s = 0.0  # wall seconds they took

    def duration(self, s: Setting) -> float:
        d = s.duration or self.plan.duration
        return min(d, self.max_duration) if self.max_duration else d

    def job(self, s: Setting, episode: int) -> campaign.Job:
        duration = self.duration(s)
        robot = str(self.second_robot) if s.second_robot else None
        return campaign.Job(policy=str(self.policy), contract=str(self.contract) if self.contract else None,
                            robot=robot, terrain=s.terrain, difficulty=s.difficulty, noise=_noise(s.noise),
                            seed=self.plan.seed, episode=episode, duration=duration, resample=RunConfig.resample,
                            commands=self.commands, mode=s.mode, perturb=s.perturb,
                            motion=str(self.motion[0]) if self.motion[0] else None, motion_fps=self.motion[1])

    def seconds_per_episode(self, s: Setting) -> float:
        """Wall seconds an episode of this setting is expected to take (from the rounds so far)."""
        rate = self.wall_s / self.sim_s if self.sim_s else 0.05  # a first guess: 20x real time on 2 cores
        return rate * self.duration(s)

    def run(self, want: dict[Setting, int]) -> None:
        """Bring each setting to at least `want[s]` episodes (episode indices continue where they stopped)."""
        todo = [(s, self.job(s, k)) for s, n in want.items() for k in range(len(self.rows.get(s, [])), n)]
        if not todo:
            return
        t = time.monotonic()
        rows = campaign.map_jobs([j for _, j in todo], self.plan.workers)
        self.wall_s += time.monotonic() - t
        self.sim_s += sum(j.duration for _, j in todo)
        for (s, _), r in zip(todo, rows):
            self.rows.setdefault(s, []).append(r)


def failed(r: dict, kind: str, mode: str = "") -> bool:
    """An episode's failure: a fall; a forward traverse also by missing the goal, a standing episode also by
    drifting more than STAND_DRIFT (net planar displacement / episode length, m/s)."""
    if r["fall_rate"]:
        return True
    if kind == "forward":
        return not r["success"]
    if kind == "start" and mode == "stand":
        return r["distance"] / max(r["episode_length"], 1e-9) > STAND_DRIFT  # m/s of net drift
    return False


def level_of(rows: list[dict], kind: str = "tracking", mode: str = "") -> rule.Level:
    """The failures of a level's episodes (`failed`) and their tracking errors."""
    fails = sum(1 for r in rows if failed(r, kind, mode))
    return rule.Level(fails, tuple(float(r["tracking_error_lin"]) for r in rows))


def run_battery(runner: Runner, checks: list[Check], echo=lambda m: None) -> dict:
    """Run the checks; returns {"checks": [...], "episodes", "wall_s", "budget_spent"}."""
    plan = runner.plan
    t0 = time.monotonic()
    refs = {c.reference for c in checks if c.reference is not None}
    runner.run({s: plan.reference_episodes for s in sorted(refs, key=Setting.label)})
    searches = {c.name: Search(len(c.levels), c.required_index) for c in checks}
    spent = False
    while True:
        want: dict[Setting, int] = {}
        for c in checks:
            se = searches[c.name]
            # tracking is judged against the reference's episodes (a forward traverse: falls and the goal only)
            ref_rows = runner.rows.get(c.reference) if c.reference and c.kind != "forward" else None
            ref = rule.of_rows(ref_rows) if ref_rows else None
            while (k := se.next()) is not None:
                s = c.settings[k]
                rows = runner.rows.get(s, [])
                d = rule.decide(level_of(rows, c.kind, s.mode), ref, plan.alpha) if rows else None
                if d is None:
                    want[s] = max(want.get(s, 0), plan.batch)
                    break
                if d == rule.OPEN and len(rows) < plan.cap:
                    want[s] = max(want.get(s, 0), min(plan.cap, len(rows) + plan.batch))
                    break
                se.tell(k, d)
        if not want:
            break
        left = plan.budget_s - (time.monotonic() - t0)
        fits, cost = {}, 0.0
        for s, n in want.items():
            extra = (n - len(runner.rows.get(s, []))) * runner.seconds_per_episode(s)
            if cost + extra <= left:
                fits[s], cost = n, cost + extra
        if not fits:
            spent = True
            break
        echo(f"round: {sum(n - len(runner.rows.get(s, [])) for s, n in fits.items())} episodes at {len(fits)} levels")
        runner.run(fits)
    return {"checks": [_result(c, searches[c.name], runner) for c in checks],
            "episodes": sum(len(r) for r in runner.rows.values()), "wall_s": time.monotonic() - t0,
            "budget_spent": spent}


def _stats(rows: list[dict], kind: str = "tracking", mode: str = "") -> dict:
    lv = level_of(rows, kind, mode)
    drift = [r["distance"] / max(r["episode_length"], 1e-9) for r in rows]  # m/s of net planar drift
    return {"episodes": lv.n, "failures": lv.falls, "falls": sum(1 for r in rows if r["fall_rate"]),
            "tracking_error_lin": lv.track_mean, "tracking_se": lv.track_se if lv.n > 1 else None,
            "joint_power": _mean(rows, "joint_power"), "success": _mean(rows, "success"),
            "drift": sum(drift) / len(drift) if drift else None}


def _mean(rows: list[dict], k: str) -> float | None:
    return sum(float(r[k]) for r in rows) / len(rows) if rows else None


def _result(c: Check, se: Search, runner: Runner) -> dict:
    levels = []
    for k, v in enumerate(c.levels):
        rows = runner.rows.get(c.settings[k])
        if rows:
            levels.append({"level": v, "decision": se.decided.get(k, rule.OPEN),
                           **_stats(rows, c.kind, c.settings[k].mode),
                           "episode_rows": [{"episode": r["episode"], "fell": bool(r["fall_rate"]),
                                             "tracking_error_lin": r["tracking_error_lin"],
                                             "episode_length": r["episode_length"], "success": r["success"],
                                             "failed": failed(r, c.kind, c.settings[k].mode)}
                                            for r in rows]})
    lo, hi = se.margin()
    out = {"name": c.name, "kind": c.kind, "axis": c.axis, "side": c.side, "required": c.required,
           "verdict": se.verdict, "setting": c.settings[c.required_index].label(),
           "reference": c.reference.label() if c.reference else None, "levels": levels,
           "episodes": sum(x["episodes"] for x in levels)}
    if len(c.levels) > 1:
        out["grid"] = list(c.levels)
        out["margin"] = {"passes_to": c.levels[lo] if lo >= 0 else None,
                         "fails_from": c.levels[hi] if hi < len(c.levels) else None,
                         "open_levels": [c.levels[k] for k, d in se.decided.items() if d == rule.OPEN]}
    if c.reference is not None and runner.rows.get(c.reference):
        out["reference_stats"] = _stats(runner.rows[c.reference])
    if se.next() is not None:  # the rounds stopped with this check's search unfinished
        out["why_open"] = "the budget was spent first"
    return out


def grid_edge(runner: Runner, check: Check, n: int) -> int:
    """The dense grid the search stands in for: every level with n episodes, judged by the envelope's
    fixed-n rule (falls <= 1 in 16 of them, tracking <= 1.25x the reference, every level from nominal
    passing); the index of the first failing level (len(levels): none fails). For benchmarks and tests."""
    from cmr_deploy.study.report.envelope import FALLS_OK, TRACK_OK

    runner.run({check.reference: n, **{s: n for s in check.settings}})
    ref = rule.of_rows(runner.rows[check.reference])
    for k, s in enumerate(check.settings):
        lv = rule.of_rows(runner.rows[s])
        if lv.falls / lv.n > FALLS_OK or lv.track_mean > TRACK_OK * ref.track_mean:
            return k
    return len(check.levels)
