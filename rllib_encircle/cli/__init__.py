"""The ``encircle`` command line: ``encircle COMMAND --help`` explains each subcommand.

One module per subcommand, each with a ``register(sub)`` that adds its parser and the function that runs it:

- ``eval`` (:mod:`~.eval`): run a policy (built-in or a trained checkpoint) for a number of episodes and
  report collision-free S%, S%, MPR, MEL and the collision rate; optionally JSON, a picture, diagnostics;
- ``rollout`` (:mod:`~.rollout`): record episodes as MCAP files for Foxglove;
- ``train`` (:mod:`~.train`): train the shared policy with PPO under Ray Tune;
- ``imitate`` (:mod:`~.imitate`): clone the scripted controller into a module (a warm start for train);
- ``results`` (:mod:`~.results`): a training run's tables, or one policy on the paper's grid, beside the
  paper's figures;
- ``plot`` (:mod:`~.plot`): a training run's evaluation curve;
- ``mcap`` (:mod:`~.mcap`): check episode files, draw one;
- ``export`` (:mod:`~.export`): a trained module as one robot's policy (ONNX graphs, safetensors);
- ``bench`` (:mod:`~.bench`): throughput benchmarks.

:mod:`~.common` holds the policy and task options they share. Importing the CLI loads neither torch, Ray
nor matplotlib: a subcommand imports them when it runs.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from rllib_encircle import __version__, cpu_waiting
from rllib_encircle.cli import bench, export, imitate, mcap, plot, results, rollout, train
from rllib_encircle.cli import eval as eval_command
from rllib_encircle.cli.common import Parser

BROKEN_PIPE_STATUS = 128 + 13
"""Exit status when stdout's reader closed it early: a shell's for death by SIGPIPE."""
TRAINING_COMMANDS = ("train", "imitate")
"""Commands whose own process (imitate) or Ray workers (train) learn: their torch threads spin (cpu_waiting).
``encircle bench model`` and ``bench train`` choose so themselves, as they measure a training's learner."""
SUBCOMMANDS = (eval_command, rollout, train, imitate, results, plot, mcap, export, bench)
"""The subcommand modules, in the order ``encircle --help`` lists them."""


def build_parser() -> argparse.ArgumentParser:
    """The ``encircle`` argument parser with all its subcommands."""
    parser = Parser(
        prog="encircle",
        description="Multi-robot cooperative target encirclement (encircle_v0): evaluate, record, train and "
        "report on policies.",
        epilog="Run 'encircle COMMAND --help' for the options of a command.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``encircle`` console script.

    Args:
        argv: arguments without the program name (default ``sys.argv[1:]``).

    Returns:
        The exit status (0 on success); usage errors exit through ``SystemExit(2)`` with one line.
    """
    try:
        parser = build_parser()
        args, unknown = parser.parse_known_args(sys.argv[1:] if argv is None else list(argv))
        if unknown:  # named by the subcommand's parser, as its other errors are
            getattr(args, "subparser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
        if args.command in TRAINING_COMMANDS:
            cpu_waiting.spin_in_this_process()  # before torch loads: this process does the heavy work
        return int(args.run(args, args.subparser))
    except BrokenPipeError:  # the reader went away (`encircle eval ... | head`): stop quietly, as Unix tools do
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the interpreter's last flush does not raise again
        return BROKEN_PIPE_STATUS
