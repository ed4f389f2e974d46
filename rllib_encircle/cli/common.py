"""What the ``encircle`` subcommands share: which policy acts, on which task, and where their outputs go.

:func:`add_policy_arguments` and :func:`add_task_arguments` add the options; :func:`policy_of` and
:func:`eval_config` read them, so that a bad value is a one-line usage error naming the option. The output
checks (:func:`check_output_file`, :func:`check_output_folder`) refuse a path that cannot be written before
any work runs.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from rllib_encircle.argtypes import bounded, setting
from rllib_encircle.policies.base import Policy
from rllib_encircle.policies.checkpoint_info import task_config, trained_actions, trained_frame
from rllib_encircle.policies.learned import LearnedPolicy, SampledPolicy, load_policy
from rllib_encircle.policies.registry import POLICY_NAMES, make_policy
from rllib_encircle.policies.scripted import KEEP_CLEAR, ScriptedParams, ScriptedPolicy
from rllib_encircle.policies.shield import ShieldedPolicy, ShieldParams
from rllib_encircle.sim.config import ACTION_SETS, FRAMES, EnvConfig

MAX_TEAM = 64
"""EnvConfig's bound on max_robots."""
MAX_EPISODES = 10_000_000
MAX_SEED = 2**63 - 1
FIELD_OPTIONS = {
    "n_robots": "--robots",
    "max_robots": "--robots",
    "n_obstacles": "--obstacles",
    "max_obstacles": "--obstacles",
    "target_speed": "--target-speed",
    "frame": "--frame",
    "obstacle_on_circle": "--obstacle-on-circle",
}
"""EnvConfig field -> the option that sets it, so that a config error names what the user typed."""

PolicyMaker = Callable[[EnvConfig], Policy]
"""A fresh acting policy for a task (a sampled one restarts its draws from ``--seed``)."""


class Parser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose subcommands may have a default one.

    With ``default_subcommand = "run"``, ``encircle results RUN_DIR`` reads as ``encircle results run
    RUN_DIR``: the default is put in front of arguments that do not start with a subcommand's name or ask
    for help.
    """

    default_subcommand: str | None = None

    def parse_known_args(  # type: ignore[override]
        self, args: Sequence[str] | None = None, namespace: argparse.Namespace | None = None
    ) -> tuple[argparse.Namespace, list[str]]:
        if self.default_subcommand is not None and args is not None:
            args = list(args)
            names = {name for action in self._subparsers_actions() for name in action.choices}
            if not args or (args[0] not in names and args[0] not in ("-h", "--help")):
                args.insert(0, self.default_subcommand)
        return super().parse_known_args(args, namespace)

    def _subparsers_actions(self) -> list[argparse._SubParsersAction[Any]]:
        return [a for a in self._actions if isinstance(a, argparse._SubParsersAction)]

    def error(self, message: str) -> NoReturn:
        """Exit with status 2 and one line, ``PROG: error: MESSAGE`` (no usage block: ``--help`` has it)."""
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def add_policy_arguments(sub: argparse.ArgumentParser) -> None:
    """``--policy`` or ``--checkpoint``: which policy acts (read by :func:`policy_of`)."""
    source = sub.add_mutually_exclusive_group()
    source.add_argument("--policy", choices=POLICY_NAMES, default=None, help="a built-in policy (default scripted)")
    source.add_argument(
        "--checkpoint",
        metavar="PATH",
        default=None,
        help="a trained policy: an algorithm checkpoint or a module dir, e.g. rllib_encircle/pretrained/"
        "table2_best (greedy actions; no Ray needed)",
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


def add_shield_arguments(sub: argparse.ArgumentParser) -> None:
    """``--shield`` and ``--shield-param``: the optional safety filter over the acting policy (read by
    :func:`shield_params`)."""
    sub.add_argument(
        "--shield",
        action="store_true",
        help="run the policy behind the optional safety filter (rllib_encircle/policies/shield.py): each robot "
        "keeps its action unless its own short prediction of it touches a robot or an obstacle, then takes the "
        "policy's most preferred safe action; the figures are then the filtered policy's, not the policy's alone",
    )
    sub.add_argument(
        "--shield-param",
        metavar="KEY=VALUE",
        type=setting,
        action="append",
        default=[],
        help="with --shield: override one of its settings (repeatable), e.g. robot_margin=0.02; the names are "
        "the fields of rllib_encircle.policies.shield.ShieldParams",
    )


def shield_params(args: argparse.Namespace, parser: argparse.ArgumentParser) -> ShieldParams | None:
    """The filter's settings with ``--shield`` (None without); a bad ``--shield-param`` is a usage error."""
    if args.shield_param and not args.shield:
        parser.error("argument --shield-param: only with --shield")
    if not args.shield:
        return None
    try:
        return ShieldParams.from_dict(dict(args.shield_param), "--shield-param")
    except ValueError as err:
        parser.error(str(err))


def with_shield(make: PolicyMaker, label: str, shield: ShieldParams | None) -> tuple[PolicyMaker, str]:
    """``make`` and ``label`` behind the filter with ``shield``'s settings; as they are with None."""
    if shield is None:
        return make, label
    return (lambda task: ShieldedPolicy(make(task), task, shield)), f"{label} shield ({shield.label()})"


def add_task_arguments(sub: argparse.ArgumentParser) -> None:
    """The task (n, m, v_T) and :func:`add_setting_arguments`, shared by ``eval`` and ``rollout`` (read by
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
    add_setting_arguments(sub)


def add_setting_arguments(sub: argparse.ArgumentParser) -> None:
    """The hard-layout share, observation frame, action set and seed of a task (``results grid`` too)."""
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


def option_message(err: ValueError) -> str:
    """An EnvConfig error with the option that sets its field in front (``argument --robots: ...``)."""
    message = str(err)
    field = message.split("=", 1)[0].split(" ", 1)[0]
    option = FIELD_OPTIONS.get(field)
    return f"argument {option}: {message}" if option else message


def config_for(args: argparse.Namespace, robots: int, obstacles: int, target_speed: float) -> EnvConfig:
    """The task (n, m, v_T) with the frame, action set and hard-layout share of ``args``
    (:func:`~rllib_encircle.policies.checkpoint_info.task_config`; padding raised to fit).

    Raises:
        ValueError: a value EnvConfig rejects; the message names the option.
    """
    try:
        return task_config(
            robots,
            obstacles,
            target_speed,
            args.frame,
            getattr(args, "checkpoint", None),
            obstacle_on_circle=args.obstacle_on_circle,
            actions=args.actions,
        )
    except ValueError as err:
        raise ValueError(option_message(err)) from None


def eval_config(args: argparse.Namespace) -> EnvConfig:
    """The EnvConfig that the :func:`add_task_arguments` options describe (padding raised to fit the task).

    Raises:
        ValueError: a value EnvConfig rejects; the message names the option.
    """
    return config_for(args, args.robots, args.obstacles, args.target_speed)


def policy_maker(
    args: argparse.Namespace, config: EnvConfig, parser: argparse.ArgumentParser
) -> tuple[PolicyMaker, str]:
    """A maker of the acting policy for a task like ``config``, and the policy's label (the checkpoint's
    absolute path or the built-in name, with the scripted settings).

    A checkpoint is loaded once and checked against ``config`` (frame, action set); a bad option is a usage
    error (exit 2) naming it.
    """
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
        learned = _load_checkpoint(args.checkpoint, parser)
        if learned.n_actions != config.n_actions:
            parser.error(
                f"argument --checkpoint: the policy has {learned.n_actions} actions, the task {config.n_actions} "
                "(its action set differs; the checkpoint has no config.json that says which)"
            )
        label = os.path.abspath(args.checkpoint)
        if args.sample:
            seed = args.seed
            return (lambda _config: SampledPolicy(learned, seed=seed)), label
        return (lambda _config: learned), label
    name = args.policy or "scripted"
    if args.scripted_param:
        if name not in ("scripted", "scripted_clear"):
            parser.error(f"argument --scripted-param: only the scripted policy has settings, not {name!r}")
        overrides = dict(args.scripted_param)
        preset = KEEP_CLEAR if name == "scripted_clear" else {}
        try:
            params = ScriptedParams.from_dict({**preset, **overrides}, "--scripted-param")
        except ValueError as err:
            parser.error(str(err))
        shown = ", ".join(f"{k}={v}" for k, v in overrides.items())
        return (lambda task: ScriptedPolicy(task, params)), f"{name} ({shown})"
    seed = args.seed
    return (lambda task: make_policy(name, task, seed=seed)), name


def policy_of(args: argparse.Namespace, config: EnvConfig, parser: argparse.ArgumentParser) -> tuple[Policy, str]:
    """The acting policy for ``config`` and its label (:func:`policy_maker`)."""
    make, label = policy_maker(args, config, parser)
    return make(config), label


def actions_note(args: argparse.Namespace) -> str:
    """The suffix " (sampled actions)" for the policy label under ``--sample``, else an empty string."""
    return " (sampled actions)" if args.sample else ""


def _load_checkpoint(path: str, parser: argparse.ArgumentParser) -> LearnedPolicy:
    """The greedy policy of a checkpoint; a bad path is a usage error naming ``--checkpoint``."""
    try:
        return load_policy(path)
    except (FileNotFoundError, ValueError, ImportError) as err:
        parser.error(f"argument --checkpoint: {err}")


def _cannot_create_in(folder: Path) -> str | None:
    """Why nothing can be made at or in ``folder`` (which need not exist yet), or None if it can.

    Tries for real, and leaves nothing behind: a temporary file in ``folder`` when it exists, else a
    temporary folder in its nearest existing parent (which the command will create ``folder`` in).
    """
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        return f"{str(existing)!r} is not a folder"
    try:
        if existing == folder:
            handle, name = tempfile.mkstemp(dir=existing, prefix=".encircle-check-")
            os.close(handle)
            os.unlink(name)
        else:
            os.rmdir(tempfile.mkdtemp(dir=existing, prefix=".encircle-check-"))
    except OSError as err:
        return f"nothing can be created in {str(existing)!r} ({err.strerror or err})"
    return None


def check_output_file(parser: argparse.ArgumentParser, option: str, path: str | os.PathLike[str] | None) -> None:
    """Refuse (one line, exit 2) an output file ``option`` that cannot be written: a folder, or a file whose
    folder cannot be made or written in. Nothing is created; None (the option not given) passes."""
    if path is None:
        return
    target = Path(path).absolute()
    if target.is_dir():
        _refuse(parser, option, f"{str(path)!r} is a folder; give a file name")
    problem = _cannot_create_in(target.parent)
    if problem is not None:
        _refuse(parser, option, f"cannot write {str(path)!r}: {problem}")


def check_output_folder(parser: argparse.ArgumentParser, option: str, path: str | os.PathLike[str]) -> None:
    """Refuse (one line, exit 2) an output folder ``option`` that exists as something else or cannot be
    made or written in. Nothing is created."""
    target = Path(path).absolute()
    if target.exists() and not target.is_dir():
        _refuse(parser, option, f"{str(path)!r} exists and is not a folder")
    problem = _cannot_create_in(target)
    if problem is not None:
        _refuse(parser, option, f"cannot write in {str(path)!r}: {problem}")


def _refuse(parser: argparse.ArgumentParser, option: str, message: str) -> NoReturn:
    parser.error(f"argument {option}: {message}")


def make_parent(path: str | os.PathLike[str]) -> None:
    """Create the folder of an output file (checked by :func:`check_output_file`)."""
    Path(path).absolute().parent.mkdir(parents=True, exist_ok=True)
