"""cmr-train: distil a student by DAgger (`learn.distill_runner`) or fine-tune the teacher by PPO
(`learn.finetune_runner`)."""

from __future__ import annotations

from pathlib import Path

import click

from cmr_deploy.cli.common import command, one_line_errors
from cmr_deploy.core import smoke as smoke_run
from cmr_deploy.core.errors import CmrError


@command(name="cmr-train")
@click.option(
    "--algo",
    type=click.Choice(["dagger", "ppo"]),
    default="dagger",
    show_default=True,
    help="dagger: distil a student (--method); ppo: fine-tune the teacher with the height map.",
)
@click.option("--method", type=click.Choice(["cmr", "him", "lcp", "naive"]), default="cmr", show_default=True)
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
@click.option("--iterations", default=3000, show_default=True, type=int)
@click.option("--minutes", default=0.0, show_default=True, type=float, help="Wall-clock budget (0: none).")
@click.option("--envs", default=64, show_default=True, type=int)
@click.option(
    "--workers",
    type=int,
    help="Rollout processes (default: 1 for DAgger, beside the learner's own environments; 2 for PPO).",
)
@click.option(
    "--learner-envs",
    default=32,
    show_default=True,
    type=int,
    help="DAgger: environments the learner's process steps itself between its updates (of --envs).",
)
@click.option("--group", default=16, show_default=True, type=int, help="Environments batched on one terrain.")
@click.option("--steps", default=8, show_default=True, type=int, help="Rollout steps per environment per iteration.")
@click.option("--updates", default=4, show_default=True, type=int, help="Minibatch updates per iteration.")
@click.option(
    "--keep-up/--no-keep-up",
    default=False,
    show_default=True,
    help="DAgger: stop an iteration's updates early (after one, at most --updates) when another would make the "
    "workers wait (the sample reuse follows the machine; timing-dependent; the count is in the progress lines).",
)
@click.option("--batch", default=512, show_default=True, type=int, help="Minibatch size.")
@click.option("--seed", default=0, show_default=True, type=int)
@click.option("--resume", is_flag=True, help="Continue from <out>.state.pt.")
@click.option("--init", type=click.Path(path_type=Path), help="Start from this checkpoint's weights (fine-tuning).")
@click.option(
    "--alpha-proprio",
    default=0.0,
    show_default=True,
    type=float,
    help="Proprioceptive training noise: each episode draws alpha ~ U(0, this). 0 is the paper's setting.",
)
@click.option(
    "--noise-terms",
    default="",
    help="DAgger: the proprioceptive terms --alpha-proprio noises, comma-separated (dof_pos, dof_vel, "
    "base_lin_vel, base_ang_vel, projected_gravity); empty: all of them.",
)
@click.option(
    "--beta-zero",
    default=0.4,
    show_default=True,
    type=float,
    help="Fraction of iterations where the teacher's action share reaches 0 (0: pure DAgger from the start).",
)
@click.option(
    "--max-difficulty",
    default=0.6,
    show_default=True,
    type=float,
    help="Each terrain patch's difficulty is drawn from U(--min-difficulty, this).",
)
@click.option(
    "--min-difficulty",
    default=0.0,
    show_default=True,
    type=float,
    help="DAgger: the least terrain difficulty drawn (at most --max-difficulty).",
)
@click.option(
    "--terrain",
    "terrains",
    multiple=True,
    help="Training terrains, each on an equal share of the environment groups (repeatable; default flat, uneven).",
)
@click.option(
    "--history",
    default=6,
    show_default=True,
    type=int,
    help="Frames of proprioceptive history the student sees (the shipped students: 6, 0.12 s at 50 Hz).",
)
@click.option(
    "--renew-terrain",
    default=0,
    show_default=True,
    type=int,
    help="DAgger: every N iterations each environment group gets a new terrain patch (seed and difficulty drawn "
    "again), its episodes restarting; 0: one patch per group for the whole run.",
)
@click.option(
    "--perturb",
    "perturb",
    multiple=True,
    help="DAgger: a reality-gap axis of the training environments NAME=VALUE, repeatable, as cmr-sim2sim's "
    "(e.g. push_mps=0.5 --perturb push_interval_s=3: the student meets states the teacher recovers from).",
)
@click.option(
    "--memory",
    default=0,
    show_default=True,
    type=int,
    help="DAgger: the student's GRU hidden size (0: none). A student with memory exports with its state.",
)
@click.option(
    "--hard-weight",
    default=0.0,
    show_default=True,
    type=float,
    help="DAgger: imitation weighted toward the samples copied worst, each weight 1 + K x its squared error over "
    "the minibatch's mean (0: the plain mean square).",
)
@click.option(
    "--action-noise",
    default=0.0,
    show_default=True,
    type=float,
    help="DAgger: Gaussian noise of this std (action units) added to every executed action in the rollouts (DART), "
    "so the teacher labels the states the student's own errors lead to (0: none).",
)
@click.option(
    "--takeover",
    default=0.0,
    show_default=True,
    type=float,
    help="DAgger: where the student's action parts from the teacher's by a mean square over joints above this, the "
    "teacher acts for the next --takeover-steps steps (HG-DAgger), so the data holds its recoveries (0: never).",
)
@click.option(
    "--takeover-steps", default=50, show_default=True, type=int, help="DAgger: policy steps of each takeover."
)
@click.option("--lr", default=3e-4, show_default=True, type=float, help="Adam learning rate.")
@click.option("--gp-weight", default=1e-6, show_default=True, type=float, help="LCP: gradient-penalty weight.")
@click.option(
    "--recipe", default="", help="Name of the training recipe this run is a stage of (kept in the checkpoint)."
)
@click.option(
    "--precision",
    type=click.Choice(["auto", "bf16", "fp32"]),
    default="auto",
    show_default=True,
    help="DAgger learner arithmetic: bf16 autocast (fp32 weights and optimizer), fp32, or auto (bf16 where the "
    "CPU has native bf16: AVX512-BF16 or AMX).",
)
@click.option(
    "--compile",
    "compile_",
    type=click.Choice(["auto", "on", "off"]),
    default="auto",
    show_default=True,
    help="DAgger learner's loss graph through torch.compile (needs a C++ compiler; auto: where one is found; "
    "never for LCP).",
)
@click.option("--smoke", is_flag=True, help="One short iteration (for tests).")
@one_line_errors
def main(
    algo,
    method,
    out,
    teacher,
    teacher_contract,
    iterations,
    minutes,
    envs,
    workers,
    learner_envs,
    group,
    steps,
    updates,
    keep_up,
    batch,
    seed,
    resume,
    init,
    alpha_proprio,
    noise_terms,
    beta_zero,
    max_difficulty,
    min_difficulty,
    terrains,
    history,
    renew_terrain,
    perturb,
    memory,
    hard_weight,
    action_noise,
    takeover,
    takeover_steps,
    lr,
    gp_weight,
    recipe,
    precision,
    compile_,
    smoke,
):
    """Distill a student (CMR or a baseline) from a teacher ONNX policy by DAgger in the project's MuJoCo env."""
    try:
        from cmr_deploy.learn.config import TrainConfig
        from cmr_deploy.learn.distill import smoke_config
        from cmr_deploy.learn.distill_runner import train as run_training
    except ImportError as e:
        raise CmrError(f"cmr-train needs torch ({e.name} is missing): pip install 'cmr-deploy[train]'") from None
    from cmr_deploy.core import checks
    from cmr_deploy.sim.perturb import Perturbation

    if algo == "ppo":
        workers = 2 if workers is None else workers
        return _train_ppo(
            out, teacher, teacher_contract, iterations, minutes, envs, workers, seed, resume, smoke, alpha_proprio
        )
    from cmr_deploy.learn.teacher import carries_contract
    from cmr_deploy.learn.teacher import teacher_contract as contract_of

    if teacher and not teacher_contract and carries_contract(str(teacher)):
        teacher_contract = ""  # a cmr-export teacher: its contract from its own metadata
    if out is None:  # checkpoints/<method>_g1_<the teacher's action joints>dof.pt
        dof = 29
        if teacher and teacher_contract is not None:
            dof = len(contract_of(str(teacher), str(teacher_contract)).action_joints)
        out = Path("checkpoints") / f"{method}_g1_{dof}dof.pt"
    out = str(out)
    checks.output_file("--out", Path(out))
    workers = TrainConfig.workers if workers is None else workers
    if smoke:
        cfg = smoke_config(out, method)
    else:
        _check_budget(iterations, minutes, envs, workers, seed)
        checks.integer("--group", group, 1, 4096)
        checks.integer("--learner-envs", learner_envs, 0, 4096)
        checks.integer("--steps", steps, 2, 10_000)
        checks.integer("--updates", updates, 1, 10_000)
        checks.integer("--batch", batch, 2, 1_000_000)
        checks.number("--max-difficulty", max_difficulty, 0.0, 1.0)
        checks.number("--min-difficulty", min_difficulty, 0.0, max_difficulty)
        checks.number("--alpha-proprio", alpha_proprio, 0.0, 10.0)
        checks.number("--beta-zero", beta_zero, 0.0, 1.0)
        noise_terms = _noise_terms(noise_terms)
        checks.number("--lr", lr, 0.0, 1.0, lo_open=True)
        checks.integer("--history", history, 1, 100)
        checks.integer("--memory", memory, 0, 1024)
        checks.integer("--renew-terrain", renew_terrain, 0, 1_000_000)
        checks.number("--gp-weight", gp_weight, 0.0, 100.0)
        checks.number("--hard-weight", hard_weight, 0.0, 1000.0)
        checks.number("--action-noise", action_noise, 0.0, 10.0)
        checks.number("--takeover", takeover, 0.0, 100.0)
        checks.integer("--takeover-steps", takeover_steps, 1, 100_000)
        cfg = TrainConfig(
            method=method,
            out=out,
            iterations=smoke_run.cap(iterations, smoke_run.SMOKE_ITERATIONS, "--iterations", _note),
            minutes=minutes,
            envs=envs,
            workers=workers,
            learner_envs=learner_envs,
            group=group,
            steps=steps,
            updates=updates,
            keep_up=keep_up,
            batch=batch,
            seed=seed,
            train_alpha_proprio_max=alpha_proprio,
            train_noise_terms=noise_terms,
            beta_hold=min(TrainConfig.beta_hold, beta_zero / 8),
            beta_zero=beta_zero,
            max_difficulty=max_difficulty,
            min_difficulty=min_difficulty,
            history=history,
            memory=memory,
            renew_terrain=renew_terrain,
            perturb=Perturbation.parse(perturb).changed(),
            lr=lr,
            gp_weight=gp_weight,
            hard_weight=hard_weight,
            action_noise=action_noise,
            takeover=takeover,
            takeover_steps=takeover_steps,
            precision=precision,
            compile=compile_,
        )
        if terrains:
            from cmr_deploy.sim.terrain import PAPER_NAMES, TERRAINS

            names = [PAPER_NAMES.get(t, t) for t in terrains]
            bad = [t for t in names if t not in TERRAINS]
            if bad:
                raise CmrError(f"--terrain: unknown terrain '{bad[0]}' (known: {', '.join(TERRAINS)})")
            cfg.terrains = names
    if init:
        cfg.init = str(init)
    cfg.recipe = recipe
    _run_training(run_training, cfg, teacher, teacher_contract, resume)


def _noise_terms(value: str) -> tuple[str, ...]:
    """--noise-terms as a tuple of proprioceptive term names; a one-line error naming an unknown one."""
    from cmr_deploy.sim.noise import check_terms

    terms = tuple(t.strip() for t in value.split(",") if t.strip())
    check_terms(terms, "--noise-terms: unknown term")
    return terms


def _run_training(run, cfg, teacher, teacher_contract, resume) -> None:
    """Either algorithm: the teacher overrides, the run, its one-line summary."""
    if teacher:
        cfg.teacher = str(teacher)
    if teacher_contract is not None:  # "" (with --teacher alone): the teacher ONNX's own metadata
        cfg.teacher_contract = str(teacher_contract)
    infos = run(cfg, resume=resume, echo=lambda s: click.echo(s, err=True))
    click.echo(f"{cfg.out}: {infos['iterations']} iterations, {infos['samples']} samples, {infos['wall_s']} s")


def _note(message: str) -> None:
    click.echo(message, err=True)


def _check_budget(iterations, minutes, envs, workers, seed) -> None:
    """cmr-train's options common to both algorithms, each in range (one-line errors)."""
    from cmr_deploy.core import checks

    checks.integer("--iterations", iterations, 1, 10_000_000)
    checks.number("--minutes", minutes, 0.0, 7 * 24 * 60.0)
    checks.integer("--envs", envs, 1, 4096)
    checks.integer("--workers", workers, 1, 256)
    checks.integer("--seed", seed, 0, 2**63 - 1)
    if envs < workers:
        raise CmrError(f"--envs must be >= --workers, found {envs} < {workers}")


def _train_ppo(
    out, teacher, teacher_contract, iterations, minutes, envs, workers, seed, resume, smoke, alpha_proprio
) -> None:
    """cmr-train --algo ppo: the perceptive teacher (cmr_deploy/learn/finetune.py)."""
    from cmr_deploy.core import checks
    from cmr_deploy.learn.config import FinetuneConfig
    from cmr_deploy.learn.finetune_runner import finetune

    out = str(out or Path("checkpoints") / "teacher_perceptive_g1_29dof.pt")
    checks.output_file("--out", Path(out))
    if smoke:  # two iterations of the critic alone: the actor stays the teacher
        cfg = FinetuneConfig(out=out, iterations=2, envs=2, workers=1, group=2, steps=4, epochs=1, minibatches=1,
                             critic_warmup=2, log_every=1, save_every=0, terrains=["stairs_up"])  # fmt: skip
    else:
        _check_budget(iterations, minutes, envs, workers, seed)
        checks.number("--alpha-proprio", alpha_proprio, 0.0, 10.0)
        cfg = FinetuneConfig(
            out=out, iterations=smoke_run.cap(iterations, smoke_run.SMOKE_ITERATIONS, "--iterations", _note),
            minutes=minutes, envs=envs, workers=workers, seed=seed,
            alpha_proprio_max=alpha_proprio,
        )  # fmt: skip
    _run_training(finetune, cfg, teacher, teacher_contract, resume)
