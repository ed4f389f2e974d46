"""``encircle plot RUN_DIR``: a training run's evaluation success against updates, stage by stage, as a PNG."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from rllib_encircle.cli.common import check_output_file, make_parent
from rllib_encircle.reports.plots import X_AXES, plot_run
from rllib_encircle.reports.run_log import ResultsError


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle plot`` to the subcommands ``sub``."""
    plot = sub.add_parser(
        "plot",
        help="draw a training run's evaluation success against updates, stage by stage",
        description=(
            "Draw success and collision-free success (%) at every evaluation of a curriculum run, a vertical "
            "line where each stage ended, each stage's task above it and the pass threshold as a dashed line. "
            "Each trial of RUN_DIR gets its own PNG, by default TRIAL_DIR/curriculum.png; with several trials "
            "--out gets the trial's name added to its stem (its folder is created if missing). Reads the run's "
            "files only (no Ray). Exit status 2, with one line, when there is nothing to read."
        ),
    )
    plot.add_argument("run_dir", metavar="RUN_DIR", type=Path, help="a Tune trial directory or experiment directory")
    plot.add_argument("--out", metavar="PNG", type=Path, help="PNG to write (default: TRIAL_DIR/curriculum.png)")
    plot.add_argument(
        "--x", choices=X_AXES, default="updates", help="horizontal axis: PPO updates or env steps (default %(default)s)"
    )
    plot.add_argument("--trial", help="only the trials whose directory name contains this text (experiment dirs)")
    plot.set_defaults(run=run_plot, subparser=plot)
    return plot


def run_plot(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Draw each trial's PNG and name it; nothing to read is one line on stderr and exit status 2."""
    check_output_file(parser, "--out", args.out)
    if args.out is not None:
        make_parent(args.out)
    try:
        written = plot_run(args.run_dir, args.out, x=args.x, trial=args.trial)
    except ResultsError as err:
        print(f"encircle plot: error: {err}", file=sys.stderr)
        return 2
    for png in written:
        print(f"wrote {png}")
    return 0
