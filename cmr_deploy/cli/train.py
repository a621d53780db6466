"""cmr-train: distil a student by DAgger (`learn.distill_runner`) or fine-tune the teacher by PPO
(`learn.finetune_runner`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, config_options, one_line_errors
from cmr_deploy.core import smoke as smoke_run
from cmr_deploy.core.errors import CmrError
from cmr_deploy.learn.config import FinetuneConfig, TrainConfig


@command(name="cmr-train")
@click.option(
    "--algo",
    type=click.Choice(["dagger", "ppo"]),
    default="dagger",
    show_default=True,
    help="dagger: distil a student (--method); ppo: fine-tune the teacher with the height map.",
)
@click.option(
    "--out", type=click.Path(path_type=Path), help="Checkpoint (default checkpoints/<method>_g1_<teacher's DOF>dof.pt)."
)
@click.option(
    "--teacher", type=click.Path(path_type=Path), help="Teacher ONNX (default ../shared/teachers/ppo_g1_29dof.onnx)."
)
@click.option(
    "--teacher-contract",
    type=click.Path(path_type=Path),
    help="Teacher contract: TOML or a deploy config (default: with --teacher, its ONNX metadata).",
)
@click.option("--resume", is_flag=True, help="Continue from <out>.state.pt.")
@click.option("--init", type=click.Path(path_type=Path), help="DAgger: start from this checkpoint's weights.")
@click.option(
    "--terrain",
    "terrains",
    multiple=True,
    help="DAgger: training terrains, each on an equal share of the environment groups (repeatable; default flat, "
    "uneven).",
)
@click.option(
    "--noise-terms",
    default=None,
    help="DAgger: the proprioceptive terms --alpha-proprio noises, comma-separated (dof_pos, dof_vel, "
    "base_lin_vel, base_ang_vel, projected_gravity); empty: all of them.",
)
@click.option(
    "--perturb",
    "perturb",
    multiple=True,
    help="DAgger: a reality-gap axis of the training environments NAME=VALUE, repeatable, as cmr-sim2sim's "
    "(e.g. push_mps=0.5 --perturb push_interval_s=3: the student meets states the teacher recovers from).",
)
@click.option("--recipe", default=None, help="DAgger: the training recipe this run is a stage of (in the checkpoint).")
@click.option("--smoke", is_flag=True, help="One short iteration (for tests).")
@config_options(TrainConfig, ("--algo ppo", FinetuneConfig))
@one_line_errors
def main(algo, out, teacher, teacher_contract, resume, init, terrains, noise_terms, perturb, recipe, smoke, **given):
    """Distill a student (CMR or a baseline) from a teacher ONNX policy by DAgger in the project's MuJoCo env,
    or fine-tune the teacher by PPO (--algo ppo). Every option's range is its configuration's
    (`learn.config`): one line naming it when a value is out of it."""
    given = {k: v for k, v in given.items() if v is not None}
    if smoke:
        _smoke_alone(given, {"--terrain": terrains, "--noise-terms": noise_terms, "--perturb": perturb})
    if algo == "ppo":
        dagger_only = {"--init": init, "--terrain": terrains, "--noise-terms": noise_terms, "--perturb": perturb,
                       "--recipe": recipe}
        given_dagger = [k for k, v in dagger_only.items() if v]
        return _train_ppo(out, teacher, teacher_contract, resume, smoke, given, given_dagger)
    try:
        from cmr_deploy.learn.distill import smoke_config
        from cmr_deploy.learn.distill_runner import train as run_training
    except ImportError as e:
        raise _needs_torch(e) from None
    from cmr_deploy.core import checks
    from cmr_deploy.learn.teacher import carries_contract
    from cmr_deploy.learn.teacher import teacher_contract as contract_of
    from cmr_deploy.sim.perturb import Perturbation
    from cmr_deploy.sim.terrain import PAPER_NAMES

    method = given.get("method", TrainConfig.method)
    if teacher and not teacher_contract and carries_contract(str(teacher)):
        teacher_contract = ""  # a cmr-export teacher: its contract from its own metadata
    if out is None:  # checkpoints/<method>_g1_<the teacher's action joints>dof.pt
        dof = 29
        if teacher and teacher_contract is not None:
            dof = len(contract_of(str(teacher), str(teacher_contract)).action_joints)
        out = Path("checkpoints") / f"{method}_g1_{dof}dof.pt"
    out = str(out)
    checks.output_file("--out", Path(out))
    if smoke:
        cfg = smoke_config(out, method)
    else:
        cfg = TrainConfig(out=out, **given)
        cfg.beta_hold = min(cfg.beta_hold, cfg.beta_zero / 8)  # beta held at 1 for at most 1/8 of its way to 0
        cfg.train_noise_terms = tuple(t.strip() for t in (noise_terms or "").split(",") if t.strip())
        cfg.perturb = Perturbation.parse(perturb).changed()
        if terrains:
            cfg.terrains = [PAPER_NAMES.get(t, t) for t in terrains]
    if init:
        cfg.init = str(init)
    cfg.recipe = recipe or ""
    _run_training(run_training, cfg, teacher, teacher_contract, resume)


def _run_training(run, cfg, teacher, teacher_contract, resume) -> None:
    """Either algorithm: the teacher overrides, the smoke cap, the run (which checks the configuration
    before anything starts), its one-line summary."""
    cfg.iterations = smoke_run.cap(cfg.iterations, smoke_run.SMOKE_ITERATIONS, "--iterations", _note)
    if teacher:
        cfg.teacher = str(teacher)
    if teacher_contract is not None:  # "" (with --teacher alone): the teacher ONNX's own metadata
        cfg.teacher_contract = str(teacher_contract)
    infos = run(cfg, resume=resume, echo=lambda s: click.echo(s, err=True))
    click.echo(f"{cfg.out}: {infos['iterations']} iterations, {infos['samples']} samples, {infos['wall_s']} s")


def _needs_torch(e: ImportError) -> CmrError:
    return CmrError(f"cmr-train needs torch ({e.name} is missing): pip install 'cmr-deploy[train]'")


def _smoke_alone(given: dict, dagger: dict) -> None:
    """--smoke runs one short configuration of its own (`distill.smoke_config`, PPO's critic-only two
    iterations): a training option given with it would be ignored, so it is refused in one line. --method
    (the student it builds), --init and --recipe are taken."""
    from cmr_deploy.core.options import flag, options

    names = {f.name: flag(f, o) for cls in (TrainConfig, FinetuneConfig) for f, o in options(cls)}
    other = [names.get(k, k) for k in given if k != "method"] + [k for k, v in dagger.items() if v]
    if other:
        raise CmrError(f"{other[0]}: not taken with --smoke (one short iteration of its own configuration); "
                       "give it without --smoke")


def _note(message: str) -> None:
    click.echo(message, err=True)


def _train_ppo(out, teacher, teacher_contract, resume, smoke, given: dict, dagger_only: list[str]) -> None:
    """cmr-train --algo ppo: the perceptive teacher (`learn.finetune`); the options given that it shares
    with DAgger's (by flag) onto FinetuneConfig, any other one refused."""
    from cmr_deploy.core import checks
    from cmr_deploy.core.options import flag, options

    ppo = {flag(f, o): f.name for f, o in options(FinetuneConfig)}
    names = {f.name: flag(f, o) for f, o in options(TrainConfig)}
    other = dagger_only + [names[k] for k in given if names[k] not in ppo]
    if other:
        raise CmrError(f"{other[0]}: an option of --algo dagger, not of --algo ppo (its own: {', '.join(ppo)})")
    try:
        from cmr_deploy.learn.finetune_runner import finetune
    except ImportError as e:
        raise _needs_torch(e) from None

    out = str(out or Path("checkpoints") / "teacher_perceptive_g1_29dof.pt")
    checks.output_file("--out", Path(out))
    if smoke:  # two iterations of the critic alone: the actor stays the teacher
        cfg = FinetuneConfig(out=out, iterations=2, envs=2, workers=1, group=2, steps=4, epochs=1, minibatches=1,
                             critic_warmup=2, log_every=1, save_every=0, terrains=["stairs_up"])
    else:
        cfg = FinetuneConfig(out=out, **{ppo[names[k]]: v for k, v in given.items()})
    _run_training(finetune, cfg, teacher, teacher_contract, resume)
