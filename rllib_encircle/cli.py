"""The ``encircle`` command line: ``encircle <subcommand> --help`` explains each subcommand.

Subcommands:
    eval: run a policy (built-in or a trained checkpoint) for a number of episodes on the simulator
        and report S%, MPR, MEL and the collision rate; optionally write JSON and draw the first episode.
    train: train the shared policy with PPO, with checkpoints and per-iteration progress.
    imitate: clone the scripted controller into a module (a warm start for train --restore).
    sharpen: scale a module's logits (greedy actions unchanged, sampled ones sharper).
    average: average the weights of several modules of one network into one module.
    rollout: run a policy (scripted, random or a checkpoint) for K episodes and write each one as an
        MCAP file for Foxglove (layout: foxglove/encircle_layout.json).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

from rllib_encircle import cpu_waiting
from rllib_encircle.argtypes import bounded, setting
from rllib_encircle.episode_log.metadata import MAX_EPISODE, MAX_STAGE, run_name
from rllib_encircle.episode_log.writer import COMPRESSIONS, PART_SUFFIX
from rllib_encircle.evaluation import evaluate
from rllib_encircle.policies.base import POLICY_NAMES, Policy, make_policy
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy
from rllib_encircle.rollout import Interrupted, RolloutResult, catch_stop_signals, rollout_episodes
from rllib_encircle.sim.config import ACTION_SETS, FRAMES, EnvConfig, Frame
from rllib_encircle.training.average import add_average_arguments, run_average
from rllib_encircle.training.command import add_train_arguments, run_from_args
from rllib_encircle.training.imitation_command import add_imitate_arguments, run_imitate
from rllib_encircle.training.sharpen import add_sharpen_arguments, run_sharpen

if TYPE_CHECKING:
    from rllib_encircle.policies.learned import LearnedPolicy

MAX_TEAM = 64  # EnvConfig's bound on max_robots
MAX_EPISODES = 10_000_000
MAX_SEED = 2**63 - 1
TRAINING_COMMANDS = ("train", "imitate")
"""Commands whose own process (imitate) or Ray workers (train) learn: their torch threads spin (cpu_waiting)."""

# EnvConfig field -> the option that sets it, so that a config error names what the user typed.
FIELD_OPTIONS = {
    "n_robots": "--robots",
    "max_robots": "--robots",
    "n_obstacles": "--obstacles",
    "max_obstacles": "--obstacles",
    "target_speed": "--target-speed",
    "frame": "--frame",
    "obstacle_on_circle": "--obstacle-on-circle",
}


def build_parser() -> argparse.ArgumentParser:
    """The ``encircle`` argument parser with all its subcommands."""
    parser = argparse.ArgumentParser(
        prog="encircle",
        description="Multi-robot cooperative target encirclement (encircle_v0): tools.",
        epilog="Run 'encircle COMMAND --help' for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    ev = sub.add_parser(
        "eval",
        help="evaluate a policy on the simulator: S%%, MPR, MEL and collision rate",
        description=(
            "Run a policy for --episodes episodes on the batched simulator and print the success rate "
            "(S%), the mean per-step reward (MPR), the mean length of successful episodes (MEL) and the "
            "collision rate. Episodes are counted when they start, so the estimate is unbiased."
        ),
    )
    add_policy_arguments(ev)
    add_task_arguments(ev)
    ev.add_argument(
        "--episodes",
        type=bounded(int, 1, MAX_EPISODES),
        default=500,
        help="episodes to run, at least 1 (default %(default)s)",
    )
    ev.add_argument(
        "--num-worlds",
        type=bounded(int, 1, 100_000),
        default=None,
        help="worlds stepped together (default min(episodes, 100)); results depend on it",
    )
    ev.add_argument("--json", metavar="OUT", default=None, help="write the metrics as JSON to this file")
    ev.add_argument("--render", metavar="OUT.png", default=None, help="save a picture of the first episode")
    ev.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="show a progress bar on stderr (default: when stderr is a terminal)",
    )
    ev.set_defaults(run=run_eval, subparser=ev)

    ro = sub.add_parser(
        "rollout",
        help="record episodes as MCAP files for Foxglove",
        description=(
            "Run a policy for --episodes episodes and write each one to --out as an MCAP file "
            "(RUN_sSTAGE_eEPISODE.mcap, so a listing sorts by run, stage, episode): a top-down scene, "
            "per-step metrics and the config, seeds and outcome as metadata. Open them in Foxglove with "
            "foxglove/encircle_layout.json; check them with tools/mcap_info.py. A file is renamed from "
            ".mcap.part to .mcap only once its episode is complete."
        ),
    )
    add_policy_arguments(ro)
    ro.add_argument("--out", metavar="DIR", required=True, help="folder for the episode files (created if missing)")
    ro.add_argument(
        "--episodes",
        type=bounded(int, 1, MAX_EPISODE + 1),
        default=5,
        help="episodes to record, one file each (default %(default)s)",
    )
    add_task_arguments(ro)
    ro.add_argument(
        "--run",
        dest="run_name",  # "run" holds the subcommand's function
        metavar="NAME",
        default=None,
        help="run name at the start of every file name (default: the policy name or the checkpoint's folder name; "
        "characters other than letters, digits and '-' become '-')",
    )
    ro.add_argument(
        "--stage",
        type=bounded(int, 0, MAX_STAGE),
        default=0,
        help=f"curriculum stage in the file names, in [0, {MAX_STAGE}] (default %(default)s)",
    )
    ro.add_argument(
        "--compression", choices=tuple(COMPRESSIONS), default="zstd", help="chunk compression (default %(default)s)"
    )
    ro.set_defaults(run=run_rollout, subparser=ro)

    tr = sub.add_parser(
        "train",
        help="train the shared GAT+LSTM policy with PPO and write checkpoints",
        description=(
            "Train the shared policy with PPO under Ray Tune on a curriculum of tasks (--config "
            "tune_configs/NAME.yaml), or on one task described by the options. 2 env runners at 0.5 CPU by "
            "default fit a 2-core laptop. Each update prints the stage, env steps, success, mean per-step "
            "reward, episode length and throughput. The run folder gets config.json and Tune's state; its "
            "trial folder result.json, checkpoints (stage included), stages/ (the module of every passed "
            "stage), final_test.json and recorded episodes. --resume continues a killed run."
        ),
    )
    add_train_arguments(tr)
    tr.set_defaults(run=run_from_args, subparser=tr)

    im = sub.add_parser(
        "imitate",
        help="clone the scripted controller into a policy module (a warm start for train --restore)",
        description=(
            "Run the scripted controller on the batched simulator for each team size, record every robot's "
            "observation and action, and fit a fresh GAT+LSTM module to them (cross-entropy; its value head "
            "fits the discounted returns). Each further round (DAgger) lets the module act and the "
            "controller label the states it visits. Writes a module dir that 'encircle eval --checkpoint' "
            "and 'encircle train --restore' read. No Ray."
        ),
    )
    add_imitate_arguments(im)
    im.set_defaults(run=run_imitate, subparser=im)

    sh = sub.add_parser(
        "sharpen",
        help="multiply a trained module's logits by a factor: greedy actions unchanged, sampling sharper",
        description=(
            "Read a trained module, multiply its actor's output layer by --factor and write it as a new module "
            "dir. Every logit is multiplied, so greedy (argmax) actions do not change while sampled actions "
            "follow the softmax at temperature 1 / factor. PPO learns from sampled episodes: where a soft "
            "policy's sampled episodes mostly fail (large teams), 'encircle train --restore' of the sharpened "
            "module learns from episodes close to the greedy policy's. No Ray."
        ),
    )
    add_sharpen_arguments(sh)
    sh.set_defaults(run=run_sharpen, subparser=sh)

    av = sub.add_parser(
        "average",
        help="average the weights of several trained modules of one network into one module",
        description=(
            "Read two or more trained modules with the same network, frame and action set (e.g. the kept and "
            "the last module of one run, curriculum.keep_best), average their weights tensor by tensor and "
            "write the result as a new module dir, with the first one's config.json. 'encircle eval "
            "--checkpoint' and 'encircle train --restore' read it. No Ray."
        ),
    )
    add_average_arguments(av)
    av.set_defaults(run=run_average, subparser=av)
    return parser


def add_policy_arguments(sub: argparse.ArgumentParser) -> None:
    """``--policy`` or ``--checkpoint``: which policy acts (read by :func:`policy_of`)."""
    source = sub.add_mutually_exclusive_group()
    source.add_argument("--policy", choices=POLICY_NAMES, default=None, help="a built-in policy (default scripted)")
    source.add_argument(
        "--checkpoint",
        metavar="PATH",
        default=None,
        help="a trained policy: an algorithm checkpoint or a module dir (greedy actions; no Ray needed)",
    )
    sub.add_argument(
        "--scripted-param",
        metavar="KEY=VALUE",
        type=setting,
        action="append",
        default=[],
        help="with the scripted policy: override one of its settings (repeatable), e.g. approach_rate=8; "
        "the names are the fields of rllib_encircle.policies.ScriptedParams, as in a config's ppo.teacher_params",
    )
    sub.add_argument(
        "--sample",
        action="store_true",
        help="with --checkpoint: draw each action from the policy's softmax (seeded by --seed) instead of "
        "taking the argmax; the paper, and the curriculum's evaluation, use the argmax",
    )


def policy_of(args: argparse.Namespace, config: EnvConfig, parser: argparse.ArgumentParser) -> tuple[Policy, str]:
    """The acting policy and its label (the checkpoint's absolute path or the built-in name)."""
    if args.sample and args.checkpoint is None:
        parser.error("argument --sample: only a trained policy (--checkpoint PATH) can be sampled")
    if args.scripted_param and args.checkpoint is not None:
        parser.error("argument --scripted-param: only the scripted policy has settings, not a --checkpoint")
    if args.checkpoint is not None:
        frame = trained_frame(args.checkpoint)
        if frame is not None and frame != config.frame:
            parser.error(f"argument --frame: the checkpoint was trained with frame={frame!r}, not {config.frame!r}")
        trained = trained_actions(args.checkpoint)
        shown = EnvConfig.from_kwargs(**trained).action_set if trained else None
        if args.actions is not None and shown is not None and shown != args.actions:
            parser.error(f"argument --actions: the checkpoint was trained with {shown!r} actions, not {args.actions!r}")
        policy = _load_checkpoint(args.checkpoint, parser)
        if policy.n_actions != config.n_actions:
            parser.error(
                f"argument --checkpoint: the policy has {policy.n_actions} actions, the task {config.n_actions} "
                "(its action set differs; the checkpoint has no config.json that says which)"
            )
        if args.sample:
            from rllib_encircle.policies.learned import SampledPolicy

            return SampledPolicy(policy, seed=args.seed), os.path.abspath(args.checkpoint)
        return policy, os.path.abspath(args.checkpoint)
    name = args.policy or "scripted"
    if args.scripted_param:
        if name != "scripted":
            parser.error(f"argument --scripted-param: only the scripted policy has settings, not {name!r}")
        overrides = dict(args.scripted_param)
        try:
            params = ScriptedParams.from_dict(overrides, "--scripted-param")
        except ValueError as err:
            parser.error(str(err))
        shown = ", ".join(f"{k}={v}" for k, v in overrides.items())
        return ScriptedPolicy(config, params), f"scripted ({shown})"
    return make_policy(name, config, seed=args.seed), name


def _actions_note(args: argparse.Namespace) -> str:
    """The suffix " (sampled actions)" for the policy label under ``--sample``, else an empty string."""
    return " (sampled actions)" if args.sample else ""


def add_task_arguments(sub: argparse.ArgumentParser) -> None:
    """The task and seed options shared by ``eval``, ``rollout`` and the diagnostic tools (read by
    :func:`eval_config`)."""
    sub.add_argument(
        "--robots",
        type=bounded(int, 2, MAX_TEAM),
        default=4,
        help=f"team size n, in [2, {MAX_TEAM}] (default %(default)s; above 8 the padding max_robots "
        "is raised to match)",
    )
    sub.add_argument(
        "--obstacles",
        type=bounded(int, 0, MAX_TEAM),
        default=2,
        help=f"static obstacles m, in [0, {MAX_TEAM}] (default %(default)s; above 4 the padding "
        "max_obstacles is raised to match)",
    )
    sub.add_argument(
        "--target-speed",
        type=bounded(float, 0.0, 10.0),
        default=0.0,
        help="escape speed of the target in m/s, in [0, 10] (default 0: stationary; the paper uses 0.2, 0.4, 0.6)",
    )
    sub.add_argument(
        "--obstacle-on-circle",
        type=bounded(float, 0.0, 1.0),
        default=0.0,
        metavar="P",
        help="probability, in [0, 1], that an episode's first obstacle is placed where it blocks a slot "
        "of the rho circle, the hard case (default 0: the paper's uniform layouts; 1: hard layouts only)",
    )
    sub.add_argument(
        "--frame",
        choices=FRAMES,
        default=None,
        help="observation frame: absolute positions or relative to the target (default: the frame a "
        "--checkpoint was trained in, else world)",
    )
    sub.add_argument(
        "--actions",
        choices=tuple(ACTION_SETS),
        default=None,
        help="action set: 'four' axis accelerations (the paper's), 'noop' adds a no-op, 'fine' adds a no-op "
        "and four short pushes at a quarter of the force (default: the set a --checkpoint was trained "
        "with, else four)",
    )
    sub.add_argument(
        "--seed",
        type=bounded(int, 0, MAX_SEED),
        default=0,
        help="seed of the simulator and the policy, >= 0 (default %(default)s)",
    )


def eval_config(args: argparse.Namespace) -> EnvConfig:
    """The EnvConfig that ``encircle eval`` options describe (padding raised to fit the task).

    Raises:
        ValueError: a value EnvConfig rejects; the message names the option.
    """
    try:
        return task_config(
            args.robots,
            args.obstacles,
            args.target_speed,
            args.frame,
            getattr(args, "checkpoint", None),
            obstacle_on_circle=args.obstacle_on_circle,
            actions=args.actions,
        )
    except ValueError as err:
        message = str(err)
        field = message.split("=", 1)[0].split(" ", 1)[0]
        option = FIELD_OPTIONS.get(field)
        raise ValueError(f"argument {option}: {message}" if option else message) from None


def task_config(
    robots: int,
    obstacles: int,
    target_speed: float,
    frame: Frame | None = None,
    checkpoint: str | None = None,
    obstacle_on_circle: float = 0.0,
    actions: str | None = None,
) -> EnvConfig:
    """The task to evaluate: n, m and v_T, padding raised to fit them, and the observation frame and action
    set a ``checkpoint`` was trained with (``frame`` overrides the frame, default world; ``actions``, a
    name in ``ACTION_SETS``, the action set, default four); the share of hard layouts
    ``obstacle_on_circle`` (default 0, the paper's uniform ones).

    Raises:
        ValueError: a value EnvConfig rejects (the message names the EnvConfig field).
    """
    defaults = EnvConfig()
    return EnvConfig(
        n_robots=robots,
        n_obstacles=obstacles,
        target_speed=target_speed,
        max_robots=max(defaults.max_robots, robots),
        max_obstacles=max(defaults.max_obstacles, obstacles),
        frame=frame or trained_frame(checkpoint) or "world",
        **(ACTION_SETS[actions] if actions is not None else trained_actions(checkpoint)),
        obstacle_on_circle=obstacle_on_circle,
    )


def trained_env(checkpoint: str | None) -> dict[str, Any]:
    """The ``env`` section of the ``config.json`` beside a checkpoint: a stage module's own, or the run's
    that ``encircle train`` writes (searched upward from the checkpoint); {} if there is none."""
    if checkpoint is None:
        return {}
    folder = os.path.abspath(checkpoint)
    for _ in range(8):  # run/[trial/]checkpoint_N/learner_group/learner/rl_module/shared
        path = os.path.join(folder, "config.json")
        if os.path.isfile(path):
            try:
                with open(path, encoding="utf-8") as f:
                    env = json.load(f).get("env", {})
            except (OSError, ValueError, AttributeError):
                return {}
            return env if isinstance(env, dict) else {}
        folder = os.path.dirname(folder)
    return {}


def trained_frame(checkpoint: str | None) -> Frame | None:
    """The observation frame a checkpoint was trained in (:func:`trained_env`); None if unknown."""
    frame = trained_env(checkpoint).get("frame")
    return cast(Frame, frame) if frame in FRAMES else None


ACTION_FIELDS = ("noop_action", "fine_actions", "fine_action_scale")
"""The EnvConfig fields that set the action space, which a trained policy's output layer is fixed to."""


def trained_actions(checkpoint: str | None) -> dict[str, Any]:
    """The action-set fields (:data:`ACTION_FIELDS`) a checkpoint was trained with (:func:`trained_env`),
    as EnvConfig keyword arguments; a field the ``config.json`` lacks (or no ``config.json``) gets
    EnvConfig's default: four axis accelerations, the paper's action set."""
    env = trained_env(checkpoint)
    return {name: env[name] for name in ACTION_FIELDS if name in env}


def _parent_dir(path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)


def run_eval(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle eval``: evaluate, print the table, write JSON and the picture if asked."""
    try:
        config = eval_config(args)
    except ValueError as err:
        parser.error(str(err))
    if args.render is not None:
        try:
            from rllib_encircle.render import render_trajectory
        except ImportError as err:  # the renderer is optional at this layer
            parser.error(f"argument --render: rendering is unavailable ({err})")
    policy, label = policy_of(args, config, parser)
    progress = sys.stderr.isatty() if args.progress is None else args.progress
    try:
        result = evaluate(
            policy,
            config,
            episodes=args.episodes,
            seed=args.seed,
            num_worlds=args.num_worlds,
            progress=progress,
            record_first=args.render is not None,
        )
    except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    print(
        f"policy={label}{_actions_note(args)} n={config.n_robots} m={config.n_obstacles} "
        f"v_T={config.target_speed} frame={config.frame} seed={args.seed}"
    )
    print(result.format_table())
    if args.json is not None:
        _parent_dir(args.json)
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(result.to_json_dict(), f, indent=2, allow_nan=False)
            f.write("\n")
        print(f"wrote {args.json}")
    if args.render is not None:
        _parent_dir(args.render)
        if result.trajectory is None:
            raise RuntimeError("evaluate() recorded no trajectory although --render asked for one")
        render_trajectory(result.trajectory, config, args.render)
        print(f"wrote {args.render}")
    return 0


def _load_checkpoint(path: str, parser: argparse.ArgumentParser) -> LearnedPolicy:
    """The greedy policy of a checkpoint; a bad path is a usage error naming ``--checkpoint``."""
    try:
        from rllib_encircle.policies.learned import load_policy

        return load_policy(path)
    except (FileNotFoundError, ValueError, ImportError) as err:
        parser.error(f"argument --checkpoint: {err}")


def run_rollout(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``encircle rollout``: record episodes as MCAP files, one line per file."""
    try:
        config = eval_config(args)
    except ValueError as err:
        parser.error(str(err))
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        parser.error(f"argument --out: {args.out!r} exists and is not a folder")
    policy, label = policy_of(args, config, parser)
    if args.checkpoint is not None:
        kind = "checkpoint"
        folder, base = os.path.split(os.path.normpath(label))
        # Tune and the trainer name checkpoints checkpoint_00000N inside the run folder: keep the run's name.
        default_run = f"{os.path.basename(folder)}-{base}" if base.startswith("checkpoint") else base
    else:
        kind = default_run = label
    run = run_name(args.run_name if args.run_name is not None else default_run)

    def report(result: RolloutResult) -> None:
        o = result.outcome
        verdict = f"encircled in {o.length} steps" if o.success else f"not encircled in {o.length} steps"
        collisions = f", collisions at {o.collision_steps} steps" if o.collided else ""
        print(f"wrote {result.path} ({verdict}{collisions})", flush=True)

    print(
        f"policy={label}{_actions_note(args)} n={config.n_robots} m={config.n_obstacles} "
        f"v_T={config.target_speed} frame={config.frame} seed={args.seed} -> {args.out}"
    )
    try:
        with catch_stop_signals() as stop:
            results = rollout_episodes(
                policy,
                config,
                args.out,
                args.episodes,
                seed=args.seed,
                run=run,
                stage=args.stage,
                policy_label=label + _actions_note(args),
                policy_kind=kind,
                compression=args.compression,
                on_episode=report,
                check=stop.check,
            )
    except RuntimeError as err:  # spawn gives up on a layout that does not fit the arena
        parser.error(f"arguments --robots/--obstacles: {err}")
    except Interrupted as interrupted:
        print(
            f"encircle rollout: {interrupted}; finished files are complete, the episode in progress is left as "
            f"*{PART_SUFFIX}",
            file=sys.stderr,
        )
        return 128 + interrupted.signum
    successes = sum(r.outcome.success for r in results)
    print(f"{len(results)} files in {args.out}, {successes} encircled")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``encircle`` console script.

    Args:
        argv: arguments without the program name (default ``sys.argv[1:]``).

    Returns:
        The exit status (0 on success); usage errors exit through ``SystemExit(2)`` with one line.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command in TRAINING_COMMANDS:
        cpu_waiting.spin_in_this_process()  # before torch loads: this process does the heavy work
    return args.run(args, args.subparser)


if __name__ == "__main__":
    sys.exit(main())
