"""``encircle mcap info | render``: check episode MCAP files, and draw one without Foxglove."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rllib_encircle.argtypes import bounded
from rllib_encircle.cli.common import check_output_file, make_parent
from rllib_encircle.episode_log.check import check_file, format_report
from rllib_encircle.episode_log.reader import read_episode

MODES = ("png", "strip", "gif", "trajectory")
"""What ``render`` draws: one frame, a PNG strip of frames, a GIF of every step, or the trajectory on one PNG."""
SUFFIXES = {"png": ".png", "strip": ".strip.png", "gif": ".gif", "trajectory": ".trajectory.png"}
"""Default output name of each mode: FILE without ``.mcap`` plus this."""


def register(sub: argparse._SubParsersAction[Any]) -> argparse.ArgumentParser:
    """Add ``encircle mcap`` and its subcommands to the subcommands ``sub``."""
    mcap = sub.add_parser(
        "mcap",
        help="check episode MCAP files (info) or draw one as PNG or GIF (render)",
        description="The episode files of 'encircle rollout' and of a training's recorded episodes.",
    )
    inner = mcap.add_subparsers(dest="mcap_command", required=True, metavar="COMMAND")
    info = inner.add_parser(
        "info",
        help="validate episode files and print an overview of each",
        description=(
            "Check every FILE: MCAP magic, chunk, data-section and summary CRCs, a summary with statistics and "
            "chunk/message indexes that agree with the data, the expected topics, schemas and encodings, that "
            "every message decodes, that log times increase as step * dt, message counts against the outcome, "
            "and the episode/config/outcome metadata. A .mcap.part file, or one whose outcome says interrupted "
            "or closed_early, is INCOMPLETE; a file cut short (no footer) is BAD. Exit status 0 only if every "
            "file is OK, else 1."
        ),
    )
    info.add_argument("files", nargs="+", metavar="FILE", help="episode files (.mcap or .mcap.part)")
    info.add_argument("--quiet", action="store_true", help="print only the status line of each file")
    info.set_defaults(run=run_info, subparser=info)

    render = inner.add_parser(
        "render",
        help="draw an episode file: one frame or a strip of frames as PNG, a GIF, or the trajectory PNG",
        description=(
            "Rebuild the world states of FILE from its messages and draw them as encircle eval --render does "
            "(robots green, target red, obstacles black, communication edges blue, rho dashed). A file that "
            "does not read is a one-line error (exit 2)."
        ),
    )
    render.add_argument("file", metavar="FILE", help="an episode file (.mcap, or a finished .mcap.part)")
    render.add_argument("--mode", choices=MODES, default="strip", help="what to draw (default %(default)s)")
    render.add_argument(
        "--out",
        metavar="OUT",
        default=None,
        help="output path (default: FILE with .png, .strip.png, .gif or .trajectory.png)",
    )
    render.add_argument(
        "--step",
        type=int,
        default=-1,
        metavar="K",
        help="with --mode png: the state to draw, 0 the reset state, negative from the end (default -1: the last)",
    )
    render.add_argument(
        "--frames", type=bounded(int, 1, 1000), default=6, help="frames in a strip (default %(default)s)"
    )
    render.add_argument(
        "--size", type=bounded(int, 1, 8192), default=None, help="frame side in pixels (default per mode)"
    )
    render.add_argument(
        "--fps", type=bounded(float, 0.01, 1000.0), default=None, help="GIF frames per second (default 1 / dt)"
    )
    render.set_defaults(run=run_render, subparser=render)
    return mcap


def run_info(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Check each FILE, print its report; 0 only if every file is a complete, valid episode, else 1."""
    missing = next((name for name in args.files if not Path(name).is_file()), None)
    if missing is not None:  # a typo, before any file is checked: the checker's verdicts are for files
        what = "is a folder" if Path(missing).is_dir() else "does not exist"
        parser.error(f"argument FILE: {missing} {what}")
    statuses = []
    for name in args.files:
        try:
            report = check_file(name)
        except OSError as err:
            print(f"{name}: BAD\n  problem: cannot read: {err.strerror or err}")
            statuses.append("bad")
            continue
        text = format_report(report)
        print(text.splitlines()[0] if args.quiet else text)
        statuses.append(report.status)
    if len(statuses) > 1:
        print(", ".join(f"{statuses.count(s)} {s}" for s in ("ok", "incomplete", "bad")))
    return 0 if all(s == "ok" for s in statuses) else 1


def run_render(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """Read FILE and write the picture; a file that does not read is a one-line error (exit 2)."""
    # Lazy: drawing imports matplotlib, which takes a second that 'encircle --help' and 'mcap info' skip.
    from rllib_encircle.episode_log.replay import render_episode_trajectory, render_gif, render_png, render_strip

    source = Path(args.file)
    out = Path(args.out) if args.out else source.with_name(source.name.split(".mcap")[0] + SUFFIXES[args.mode])
    check_output_file(parser, "--out", out)
    try:
        episode = read_episode(source)
    except OSError as err:
        parser.error(f"argument FILE: cannot read {source}: {err.strerror or err}")
    except Exception as err:  # a truncated or foreign file: the checker's words for what is wrong with it
        report = check_file(source)
        problems = report.problems or report.incomplete or [f"{type(err).__name__}: {err}"]
        parser.error(f"argument FILE: {source} is not a complete episode file: {problems[0]}")
    make_parent(out)
    if args.mode == "png":
        try:
            index = render_png(episode, out, index=args.step, size_px=args.size or 512)
        except IndexError as err:
            parser.error(f"argument --step: {err}")
        print(f"wrote {out} (state {index} of {len(episode.scenes)})")
    elif args.mode == "strip":
        steps = render_strip(episode, out, frames=args.frames, size_px=args.size or 256)
        print(f"wrote {out} (steps {', '.join(map(str, steps))})")
    elif args.mode == "gif":
        count = render_gif(episode, out, size_px=args.size or 384, fps=args.fps)
        print(f"wrote {out} ({count} frames)")
    else:
        render_episode_trajectory(episode, out, size_px=args.size or 768)
        print(f"wrote {out}")
    return 0
