"""Issue #61, one declaration per option: every command-line option's default is written once, on a
configuration field (core.options), and what shows or shares it (a hand-written click option, another
configuration, a help text) reads it from there."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import cmr_deploy

ROOT = Path(cmr_deploy.__file__).parent


def _param(main, name: str):
    return next(p for p in main.params if p.name == name)


def _field_default(cls, name: str):
    return cls.__dataclass_fields__[name].default


def test_sim2sim_options_read_their_defaults_from_the_fields():
    from cmr_deploy.cli.sim2sim import main
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.study.sim2sim_options import Sim2simOptions

    for name in ("seeds", "terrains", "difficulties", "mode", "noise_on", "workers", "executor", "speed"):
        assert _param(main, name).default is _field_default(Sim2simOptions, name), name
    assert Sim2simOptions.terrains[0] is RunConfig.terrain
    assert Sim2simOptions.difficulties[0] is RunConfig.difficulty
    assert Sim2simOptions.mode is RunConfig.mode
    for name in ("episodes", "duration", "resample", "seed", "stand_share", "forward_speed"):  # config_options
        p = _param(main, name)
        assert p.default is None and p.help.endswith(f"[default: {_field_default(RunConfig, name)}]"), name


def test_verdict_and_identify_read_their_defaults_from_the_fields():
    from cmr_deploy.cli.identify import main as identify
    from cmr_deploy.cli.verdict import main as verdict
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.study.verdict.battery import Plan
    from cmr_deploy.study.verdict.verdict import VerdictOptions

    for name in ("workers", "seed"):
        assert _param(verdict, name).default is _field_default(VerdictOptions, name) is _field_default(Plan, name)
    assert Plan.duration is RunConfig.duration  # the battery's episodes are cmr-sim2sim's
    assert _param(identify, "episodes").default is RunConfig.episodes


def test_the_battery_and_a_clip_run_share_the_walkers_defaults():
    from cmr_deploy.evaluate.motion import ClipRun
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.policy.commands import CommandRanges
    from cmr_deploy.study.verdict.battery import Plan, Setting
    from cmr_deploy.study.verdict.run import Runner

    job = Runner(Path("p.onnx"), None, None, CommandRanges(), Plan()).job(Setting(), 0)
    assert job.resample is RunConfig.resample and job.duration is RunConfig.duration
    for clip, walker in (("episodes", "episodes"), ("seed", "seed"), ("yaw_jitter", "spawn_yaw_jitter"),
                         ("joint_jitter", "spawn_joint_jitter"), ("terrain", "terrain"), ("difficulty", "difficulty")):
        assert _field_default(ClipRun, clip) is _field_default(RunConfig, walker), clip


def test_the_defaults_did_not_change():
    from cmr_deploy.cli.identify import main as identify
    from cmr_deploy.cli.sim2sim import main as sim2sim
    from cmr_deploy.cli.verdict import main as verdict
    from cmr_deploy.evaluate.motion import ClipRun
    from cmr_deploy.evaluate.run_config import RunConfig
    from cmr_deploy.study.verdict.battery import Plan

    r = RunConfig()
    assert (r.episodes, r.duration, r.resample, r.seed, r.terrain, r.difficulty, r.mode) == (
        8, 20.0, 4.0, 0, "flat", 0.5, "random")
    assert (r.spawn_yaw_jitter, r.spawn_joint_jitter) == (0.1, 0.05)
    got = {n: _param(sim2sim, n).default for n in
           ("seeds", "terrains", "difficulties", "mode", "noise_on", "workers", "executor", "speed")}
    assert got == {"seeds": 1, "terrains": ("flat",), "difficulties": (0.5,), "mode": "random",
                   "noise_on": "proprio,percept", "workers": 1, "executor": "process", "speed": 1.0}
    assert (_param(verdict, "workers").default, _param(verdict, "seed").default) == (2, 0)
    p, q = Plan(), Plan.quick()
    assert (p.duration, p.budget_s, p.workers, p.seed, q.budget_s, q.duration) == (20.0, 600.0, 2, 0, 120.0, 10.0)
    assert _param(identify, "episodes").default == 8
    c = ClipRun()
    assert (c.episodes, c.seed, c.yaw_jitter, c.joint_jitter, c.terrain, c.difficulty) == (8, 0, 0.1, 0.05, "flat", 0.5)
    helps = {n: _param(sim2sim, n).help for n in ("vx", "vy", "yaw")}
    assert helps == {"vx": "Range of vx commands, m/s [the contract's commands, else -0.5 1.0].",
                     "vy": "Range of vy commands, m/s [the contract's commands, else -0.3 0.3].",
                     "yaw": "Range of yaw-rate commands, rad/s [the contract's commands, else -0.5 0.5]."}
    assert _param(verdict, "budget_min").help == "Wall-clock budget in minutes (default 10, --quick 2)."
    assert _param(verdict, "quick").help.endswith("<= 2 min.")


def _is_literal(node: ast.AST) -> bool:
    try:
        ast.literal_eval(node)
    except (ValueError, TypeError, SyntaxError):
        return False
    return not (isinstance(node, ast.Constant) and node.value is None)  # None: no default


def _tree(rel: str) -> ast.Module:
    return ast.parse((ROOT / rel).read_text())


def _literal_keywords(tree: ast.AST, call: str, keyword: str) -> list[str]:
    """`keyword=<a literal>` in calls to something named `call` (as `click.option`): each as source."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and ast.unparse(node.func).endswith(call):
            found += [ast.unparse(k) for k in node.keywords if k.arg == keyword and _is_literal(k.value)]
    return found


@pytest.mark.parametrize("cli", ["cli/sim2sim.py", "cli/verdict.py", "cli/identify.py"])
def test_no_command_writes_a_default_or_a_stated_default_itself(cli):
    """A click option's default (and --vx/--vy/--yaw's and --budget-min's help, which state one) is read
    from a configuration's field, never a second literal."""
    tree = _tree(cli)
    assert _literal_keywords(tree, "option", "default") == []
    stated = {"cli/sim2sim.py": ("--vx", "--vy", "--yaw"), "cli/verdict.py": ("--quick", "--budget-min")}
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and ast.unparse(node.func) == "click.option" and node.args:
            if ast.literal_eval(node.args[0]) in stated.get(cli, ()):
                assert not any(k.arg == "help" and _is_literal(k.value) for k in node.keywords), ast.unparse(node)


@pytest.mark.parametrize("rel, cls, fields", [
    ("study/sim2sim_options.py", "Sim2simOptions", ("terrains", "difficulties", "mode")),
    ("study/verdict/verdict.py", "VerdictOptions", ("workers", "seed")),
    ("study/verdict/battery.py", "Plan", ("duration",)),
    ("evaluate/motion.py", "ClipRun", ("episodes", "seed", "yaw_jitter", "joint_jitter", "terrain", "difficulty")),
])
def test_no_configuration_repeats_anothers_default(rel, cls, fields):
    body = next(n for n in ast.walk(_tree(rel)) if isinstance(n, ast.ClassDef) and n.name == cls).body
    values = {n.target.id: n.value for n in body if isinstance(n, ast.AnnAssign) and n.value is not None}
    assert [f for f in fields if _is_literal(values[f])] == []


def test_no_run_writes_the_walkers_episode_defaults_again():
    """The battery's jobs redraw commands every RunConfig.resample s; cmr-identify's --policy episodes are
    RunConfig's duration and seed."""
    assert _literal_keywords(_tree("study/verdict/run.py"), "Job", "resample") == []
    from cmr_deploy.cli import identify

    src = inspect.getsource(identify._write)
    call = next(n for n in ast.walk(ast.parse(src.strip())) if isinstance(n, ast.Call)
                and ast.unparse(n.func).endswith("policy_beside"))
    assert not any(_is_literal(a) for a in call.args[5:]) and "smoke.cap(RunConfig.duration" in ast.unparse(call)
