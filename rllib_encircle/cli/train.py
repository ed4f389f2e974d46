"""``encircle train``: the options, the recipe they describe, and its run.

``--config RECIPE.yaml`` names the recipe (:mod:`rllib_encircle.training.recipe`); ``--set KEY=VALUE`` and the
task, stop and runner options override its fields before the one parse, so every error names the field or
the option. Without ``--config`` the options describe a one-stage run. Ray is imported only when training
starts, so ``encircle --help`` stays fast.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli.common import check_output_folder
from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim.config import FRAMES
from rllib_encircle.training.config import (
    DEFAULT_ENV,
    MAX_RECORD_EPISODES,
    CurriculumParams,
    EvalParams,
    RecordParams,
    RunnerParams,
    StopParams,
    TrainConfig,
)
from rllib_encircle.training.recipe import (
    NONE,
    PREVIOUS,
    Recipe,
    RecipeError,
    TrainPhase,
    check_restores,
    load_recipe,
    parse_overrides,
    recipe_from_data,
    resolve_restore,
    with_first_restore,
)

STOP_KEYS = {"success": float, "env_steps": int, "minutes": float, "iterations": int}
"""``--stop KEY=VALUE`` keys: success sets ``curriculum.threshold``, the others the ``stop`` section."""
DEFAULT_STORAGE = "runs"


class _Defaults:
    """TrainConfig's defaults for the help texts, without building one (that imports torch and RLlib)."""

    env = DEFAULT_ENV
    env_runners = RunnerParams()
    evaluation = EvalParams()
    curriculum = CurriculumParams()
    stop = StopParams()
    record = RecordParams()
    seed = TrainConfig.__dataclass_fields__["seed"].default


INTERRUPTED_STATUS = 130
"""Exit status of a run stopped by Ctrl-C before its end (a shell's for SIGINT): resume it with --resume."""


def add_train_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the ``encircle train`` options to ``parser``; unset options leave the config's values."""
    d = _Defaults()
    parser.add_argument(
        "--config",
        metavar="RECIPE",
        default=None,
        help="a recipe (tune_configs/*.yaml): task, curriculum, network, PPO, runners, evaluation, stop, and its "
        "phases (e.g. imitate, then train); all of them run, one after the other, in the run folder",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one field of the recipe, repeatable: ppo.lr=1e-4 (every train phase), "
        "PHASE.ppo.lr=1e-4 (that phase only); VALUE is read as YAML. Errors name the field",
    )
    parser.add_argument(
        "--robots",
        type=bounded(int, 2, 64),
        default=None,
        help=f"team size n (default {d.env.n_robots}; above 8 the padding max_robots is raised)",
    )
    parser.add_argument(
        "--obstacles",
        type=bounded(int, 0, 64),
        default=None,
        help=f"obstacles m (default {d.env.n_obstacles}; above 4 the padding max_obstacles is raised)",
    )
    parser.add_argument(
        "--target-speed",
        type=bounded(float, 0.0, 10.0),
        default=None,
        help=f"target escape speed v_T in m/s, 0 = stationary (default {d.env.target_speed})",
    )
    parser.add_argument(
        "--frame",
        choices=FRAMES,
        default=None,
        help=f"positions in observations: world (paper) or target-relative (default {d.env.frame})",
    )
    parser.add_argument(
        "--num-env-runners",
        type=bounded(int, 0, 256),
        default=None,
        help=f"env runner actors (default {d.env_runners.num_env_runners}, at "
        f"{d.env_runners.num_cpus_per_env_runner} CPU each); 0 samples on the driver",
    )
    parser.add_argument(
        "--num-cpus-per-env-runner",
        type=bounded(float, 0.0, 64.0),
        default=None,
        help=f"CPUs Ray reserves per env runner (default {d.env_runners.num_cpus_per_env_runner}, which fits 2 "
        "runners and the learner on 2 cores; on a cluster 1 gives each runner its own core)",
    )
    parser.add_argument(
        "--stop",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="stop limit, repeatable: success=0.9 (the stage threshold), env_steps=N, minutes=M, iterations=N "
        f"(defaults: success={d.curriculum.threshold}, env_steps={d.stop.env_steps}, minutes={d.stop.minutes}); "
        "a finished curriculum always stops the run",
    )
    parser.add_argument(
        "--storage",
        metavar="DIR",
        default=None,
        help=f"folder of runs (default {DEFAULT_STORAGE}/); the run goes to STORAGE/NAME",
    )
    parser.add_argument(
        "--name",
        default=None,
        help="run name (default: the config file's name, or 'train', plus the date and time)",
    )
    parser.add_argument(
        "--out",
        metavar="RUN_DIR",
        default=None,
        help="the run folder itself (instead of --storage and --name)",
    )
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        default=None,
        help="continue a killed or stopped run from its last checkpoint, at the curriculum stage it reached "
        "(all other options but --wandb and --address come from the run)",
    )
    parser.add_argument(
        "--wandb",
        action="store_true",
        help="log to Weights & Biases (key from WANDB_API_KEY only; without it, offline files in the trial dir)",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="join a running Ray cluster: auto or HOST:PORT (default: start Ray on this machine)",
    )
    parser.add_argument(
        "--restore",
        metavar="CKPT",
        default=None,
        help="start from the module weights of this algorithm checkpoint (or module dir); "
        "the task comes from the options above",
    )
    parser.add_argument(
        "--start-stage",
        metavar="K",
        type=bounded(int, 0, 10**6),
        default=None,
        help="start the curriculum at stage K (0 = the first; usually with --restore of a module that passed "
        "the stages before K)",
    )
    parser.add_argument("--seed", type=bounded(int, 0, 2**31 - 1), default=None, help=f"random seed (default {d.seed})")
    parser.add_argument(
        "--eval-interval",
        type=bounded(int, 0, 10**6),
        default=None,
        help=f"greedy evaluation every this many updates, 0 = never (default {d.evaluation.interval})",
    )
    record = parser.add_mutually_exclusive_group()
    record.add_argument(
        "--record-episodes",
        metavar="K",
        type=bounded(int, 1, MAX_RECORD_EPISODES),
        default=None,
        help="record the first K greedy episodes of every evaluation round as MCAP files in "
        f"TRIAL_DIR/episodes/ (default {d.record.episodes})",
    )
    record.add_argument(
        "--no-record-episodes",
        dest="record_enabled",
        action="store_false",
        default=None,
        help="record no episodes during training",
    )
    return parser


def parse_stop(items: list[str]) -> dict[str, float | int]:
    """``["minutes=30", "env_steps=1e6"]`` -> ``{"minutes": 30.0, "env_steps": 1000000}``.

    Raises:
        ValueError: an unknown key or a value that is not a number of the key's kind.
    """
    out: dict[str, float | int] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in STOP_KEYS:
            raise ValueError(f"argument --stop: {item!r} must be KEY=VALUE with KEY one of {list(STOP_KEYS)}")
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"argument --stop: {key}={value!r} is not a number") from None
        if STOP_KEYS[key] is int:
            if not number.is_integer():
                raise ValueError(f"argument --stop: {key}={value!r} must be a whole number")
            out[key] = int(number)
        else:
            out[key] = number
    return out


OPTION_FIELDS = {
    "env.n_robots": "--robots",
    "env.max_robots": "--robots",
    "env.n_obstacles": "--obstacles",
    "env.max_obstacles": "--obstacles",
    "env.target_speed": "--target-speed",
    "env.frame": "--frame",
    "env_runners.num_env_runners": "--num-env-runners",
    "env_runners.num_cpus_per_env_runner": "--num-cpus-per-env-runner",
    "evaluation.interval": "--eval-interval",
    "record.enabled": "--no-record-episodes",
    "record.episodes": "--record-episodes",
    "seed": "--seed",
    "curriculum.start_stage": "--start-stage",
    "curriculum.threshold": "--stop",
    "stop.env_steps": "--stop",
    "stop.minutes": "--stop",
    "stop.iterations": "--stop",
}
"""Fields the plain options set (as ``--set`` would), so that an error names the option the user typed."""


def option_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--robots``, ``--stop``, ``--seed`` ... options as ``--set`` overrides (dotted keys).

    Raises:
        ValueError: a bad ``--stop`` item.
    """
    out: dict[str, Any] = {}
    task = {"n_robots": args.robots, "n_obstacles": args.obstacles, "target_speed": args.target_speed}
    out.update({f"env.{k}": v for k, v in task.items() if v is not None})
    if args.robots is not None and args.robots > DEFAULT_ENV.max_robots:
        out["env.max_robots"] = args.robots
    if args.obstacles is not None and args.obstacles > DEFAULT_ENV.max_obstacles:
        out["env.max_obstacles"] = args.obstacles
    plain = {
        "env.frame": args.frame,
        "env_runners.num_env_runners": args.num_env_runners,
        "env_runners.num_cpus_per_env_runner": args.num_cpus_per_env_runner,
        "evaluation.interval": args.eval_interval,
        "record.enabled": args.record_enabled,
        "record.episodes": args.record_episodes,
        "seed": args.seed,
        "curriculum.start_stage": args.start_stage,
    }
    out.update({k: v for k, v in plain.items() if v is not None})
    stop = parse_stop(args.stop)
    if "success" in stop:
        out["curriculum.threshold"] = stop.pop("success")
    out.update({f"stop.{k}": v for k, v in stop.items()})
    return out


def recipe_from_args(args: argparse.Namespace) -> Recipe:
    """The recipe the options describe: ``--config`` (or the defaults, one train phase), with ``--set`` and the
    plain options applied before the one parse.

    Raises:
        ValueError: a bad file, field or option (the message names it), or a missing ``--restore`` module.
    """
    sugar = option_overrides(args)
    overrides = {**parse_overrides(args.overrides), **sugar}
    try:
        if args.config is not None:
            recipe = load_recipe(args.config, overrides)
        else:
            recipe = recipe_from_data({}, "the options", overrides)
    except RecipeError as err:
        message = str(err)
        for key, option in OPTION_FIELDS.items():
            if key in sugar:
                message = message.replace(f"argument --set {key}:", f"argument {option}:")
        raise ValueError(message) from None
    given = {k.split(".", 1)[1] for k in sugar if k in ("env.n_robots", "env.n_obstacles", "env.target_speed")}
    for phase in recipe.phases:
        if isinstance(phase, TrainPhase):
            clash = sorted({k for stage in phase.config.curriculum.stages for k in stage if k in given})
            if clash:
                raise ValueError(f"--robots/--obstacles/--target-speed set {clash}, which the curriculum sets")
    single = len(recipe.phases) == 1 and isinstance(recipe.phases[0], TrainPhase)
    for option, value in (("--restore", args.restore), ("--start-stage", args.start_stage)):
        if value is not None and not single:
            names = ", ".join(p.name for p in recipe.phases)
            raise ValueError(
                f"argument {option}: the recipe has the phases {names}, which set their own starts; "
                "use --set PHASE.restore=PATH or --set PHASE.curriculum.start_stage=K"
            )
    if args.restore is not None:
        recipe = with_first_restore(recipe, args.restore)
    try:
        check_restores(recipe)
    except RecipeError as err:
        raise ValueError(f"argument --restore: {err}" if args.restore is not None else str(err)) from None
    first = recipe.phases[0]
    if isinstance(first, TrainPhase) and first.restore not in (NONE, PREVIOUS):
        _check_restored_model(resolve_restore(first.restore, None, first.name) or "", first.config)
    return recipe


def _check_restored_model(path: str, cfg: TrainConfig) -> None:
    """Raise unless the module at ``path`` was built with the run's network (same sizes and options) and has
    its tasks' number of actions."""
    # Ray loads with the module anyway; imported here so that `encircle --help` does not load it.
    from rllib_encircle.models.encircle_module import model_config_of

    policy = load_policy(path)
    task = cfg.stage_envs()[0]
    if policy.n_actions != task.n_actions:
        hint = (
            f"; give it the task's actions first: encircle imitate --init {path} --actions {task.action_set} ..."
            if policy.n_actions < task.n_actions and task.action_set != "custom"
            else ""
        )
        raise ValueError(
            f"argument --restore: {path!r} has {policy.n_actions} actions, the config's tasks {task.n_actions} "
            f"(env.noop_action={task.noop_action}, env.fine_actions={task.fine_actions}){hint}"
        )
    saved = model_config_of(policy.module.model_config)
    differ = saved.behaviour_differences(EncircleModelConfig.from_dict(cfg.model))
    if differ:
        shown = ", ".join(f"{k}={a!r} (the config: {b!r})" for k, (a, b) in differ.items())
        raise ValueError(
            f"argument --restore: {path!r} was built with {shown}; set the config's model section to match"
        )


def check_with_rllib(recipe: Recipe) -> None:
    """Run RLlib's own validation of every train phase's ``PPOConfig`` before Ray starts or anything is written.

    Raises:
        ValueError: the first phase RLlib refuses, named, with RLlib's reason.
    """
    # RLlib loads here, as it would a moment later for the run itself; `encircle --help` does not load it.
    from rllib_encircle.training.ppo_config import build_ppo_config

    rllib_logger = logging.getLogger("ray.rllib")
    level = rllib_logger.level
    rllib_logger.setLevel(logging.ERROR)  # its notes on building a config ("new API stack") come with the run
    try:
        for phase in recipe.phases:
            if isinstance(phase, TrainPhase):
                try:
                    build_ppo_config(phase.config).validate()
                except ValueError as err:
                    reason = " ".join(str(err).split())
                    raise ValueError(f"phase {phase.name}: RLlib refuses the PPO config: {reason}") from None
    finally:
        rllib_logger.setLevel(level)


def check_placement(recipe: Recipe, cpus: int | None = None) -> None:
    """Refuse a train phase whose actors a local Ray instance could never place (it would wait forever).

    A local run gets this machine's CPUs: the driver takes 1, each env runner ``num_cpus_per_env_runner``,
    each learner actor ``num_cpus_per_learner`` (without GPUs), and learners asking for GPUs need them.
    A run on a cluster (``--address``) is not checked here: its size is known only once Ray joins it.

    Raises:
        ValueError: naming the phase, the fields, what they need and what there is.
    """
    available = cpus if cpus is not None else len(os.sched_getaffinity(0))
    for phase in recipe.phases:
        if not isinstance(phase, TrainPhase):
            continue
        runners, learners = phase.config.env_runners, phase.config.learners
        need = 1.0 + runners.num_env_runners * runners.num_cpus_per_env_runner
        learner_cpus = (
            learners.num_learners * learners.num_cpus_per_learner if learners.num_gpus_per_learner == 0 else 0
        )
        if need + learner_cpus > available + 1e-9:
            parts = (
                f"1 (driver) + env_runners.num_env_runners={runners.num_env_runners} x "
                f"num_cpus_per_env_runner={runners.num_cpus_per_env_runner:g}"
            )
            if learner_cpus:
                parts += (
                    f" + learners.num_learners={learners.num_learners} x "
                    f"num_cpus_per_learner={learners.num_cpus_per_learner:g}"
                )
            raise ValueError(
                f"phase {phase.name}: {parts} = {need + learner_cpus:g} CPUs, this machine has {available}: "
                "Ray could never place them (lower them, or run on a cluster with --address)"
            )
        if learners.num_gpus_per_learner > 0:
            import torch  # only when GPUs are asked for

            gpus = torch.cuda.device_count()
            need_gpus = learners.num_gpus_per_learner * max(learners.num_learners, 1)
            if need_gpus > gpus:
                raise ValueError(
                    f"phase {phase.name}: learners.num_gpus_per_learner={learners.num_gpus_per_learner:g} x "
                    f"{max(learners.num_learners, 1)} learner(s) needs {need_gpus:g} GPUs, this machine has {gpus}"
                )


def run_location(args: argparse.Namespace) -> tuple[Path, str]:
    """(storage, name) of a new run from ``--out`` or ``--storage`` / ``--name``."""
    if args.out is not None:
        if args.storage is not None or args.name is not None:
            raise ValueError("argument --out: give either --out or --storage/--name")
        out = Path(args.out).resolve()
        return out.parent, out.name
    stem = Path(args.config).stem if args.config is not None else "train"
    name = args.name if args.name is not None else f"{stem}_{time.strftime('%Y%m%d-%H%M%S')}"
    if not name or "/" in name or name in (".", ".."):
        raise ValueError(f"argument --name: {name!r} must be a plain folder name")
    return Path(args.storage if args.storage is not None else DEFAULT_STORAGE), name


def run_from_args(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None) -> int:
    """``encircle train``: a new recipe run (or ``--resume``); prints each phase, the table and the folders.

    Returns:
        0 on success; bad options exit through ``parser.error`` (status 2) with one line, or print one
        line to stderr and return 2 without a parser.
    """
    # Ray loads only when training starts, so that `encircle --help` and the other subcommands start fast.
    from rllib_encircle.training import tune_run
    from rllib_encircle.training.recipe_run import RECIPE_FILE, is_recipe_run, resume_recipe, run_recipe

    try:
        if args.resume is not None:
            extra = [opt for opt, value in _new_run_options(args) if value]
            if extra:
                raise ValueError(f"argument --resume: the run's own config is used; drop {', '.join(extra)}")
            run_dir = Path(args.resume)
            if not is_recipe_run(run_dir) and not (run_dir / tune_run.CONFIG_FILE).is_file():
                raise ValueError(f"argument --resume: {run_dir} is not a run folder (no {RECIPE_FILE})")
        else:
            recipe = recipe_from_args(args)
            storage, name = run_location(args)
            if parser is not None:
                check_output_folder(parser, "--out" if args.out is not None else "--storage", storage / name)
            if args.address is None:
                check_placement(recipe)
            check_with_rllib(recipe)
            if (storage / name / RECIPE_FILE).exists() or (storage / name / tune_run.CONFIG_FILE).exists():
                raise ValueError(f"{storage / name} already holds a run: resume it with --resume {storage / name}")
    except ValueError as err:
        if parser is not None:
            parser.error(str(err))
        print(f"encircle train: error: {err}", file=sys.stderr)
        return 2
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)  # so that `finally` stops Ray on kill
    try:
        if args.resume is not None and is_recipe_run(args.resume):
            resume_recipe(args.resume, use_wandb=args.wandb, address=args.address)
        elif args.resume is not None:  # a single Tune run (tune_run.run) of its own
            tune_run.resume(args.resume, use_wandb=args.wandb, address=args.address)
        else:
            run_recipe(recipe, storage / name, use_wandb=args.wandb, address=args.address)
    except tune_run.TrainingInterrupted as stopped:
        folder = args.resume if args.resume is not None else storage / name
        print(f"encircle train: {stopped}; continue it with: encircle train --resume {folder}", file=sys.stderr)
        return INTERRUPTED_STATUS
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0


def _new_run_options(args: argparse.Namespace) -> list[tuple[str, Any]]:
    """Options that describe a new run (not allowed with --resume)."""
    return [
        ("--config", args.config),
        ("--set", args.overrides),
        ("--robots", args.robots),
        ("--obstacles", args.obstacles),
        ("--target-speed", args.target_speed),
        ("--frame", args.frame),
        ("--num-env-runners", args.num_env_runners),
        ("--num-cpus-per-env-runner", args.num_cpus_per_env_runner),
        ("--stop", args.stop),
        ("--storage", args.storage),
        ("--name", args.name),
        ("--out", args.out),
        ("--restore", args.restore),
        ("--seed", args.seed),
        ("--start-stage", args.start_stage),
        ("--eval-interval", args.eval_interval),
        ("--record-episodes", args.record_episodes),
        ("--no-record-episodes", args.record_enabled is False),
    ]


def _raise_interrupt(signum: int, frame: Any) -> None:
    """SIGTERM handler: unwind like Ctrl-C, so the algorithm and Ray are shut down."""
    raise KeyboardInterrupt(f"signal {signum}")


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle train`` to the subcommands ``sub``."""
    tr = sub.add_parser(
        "train",
        help="train the shared GAT+LSTM policy with PPO and write checkpoints",
        description=(
            "Run a recipe (--config tune_configs/NAME.yaml) end to end: each of its phases in turn (a clone "
            "of the scripted controller, PPO under Ray Tune on a curriculum of tasks, ...), each continuing "
            "the module of the one before, then print its table beside the paper's. Without --config the "
            "options describe one PPO run on one task. 2 env runners at 0.5 CPU by default fit a 2-core "
            "laptop. Each update prints the stage, collision-free and plain success, mean per-step reward, "
            "episode length and throughput. The run folder holds recipe.json, one folder per phase (a train "
            "phase's trial folder: result.json, checkpoints, stages/ with the module of every passed stage, "
            "final_test.json, recorded episodes) and table.md. --resume continues a killed run at the phase "
            "it was in. Read a run with 'encircle results RUN_DIR/PHASE' and 'encircle plot RUN_DIR/PHASE'."
        ),
    )
    add_train_arguments(tr)
    tr.set_defaults(run=run_from_args, subparser=tr)
    return tr
