"""Render an episode MCAP file without Foxglove: a PNG strip of frames, a GIF, or the trajectory PNG.

The pictures are drawn by ``rllib_encircle/render.py`` from the world states rebuilt from the file's
messages (robots green, target red, obstacles black, communication edges blue, rho dashed).

Examples:
    python tools/mcap_to_png.py runs/rollouts/scripted_s000_e00000000.mcap              # strip PNG beside it
    python tools/mcap_to_png.py FILE --mode gif --out episode.gif
    python tools/mcap_to_png.py FILE --mode trajectory --out episode.png
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rllib_encircle.episode_log.reader import read_episode
from rllib_encircle.episode_log.replay import (
    MODES,
    SUFFIXES,
    render_episode_trajectory,
    render_gif,
    render_strip,
)


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} is out of range [1, inf)")
    return value


def main(argv: list[str] | None = None) -> int:
    """Read FILE and write the picture; a file that does not read is a one-line error (exit 1)."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("file", metavar="FILE", help="an episode file (.mcap, or a finished .mcap.part)")
    parser.add_argument("--mode", choices=MODES, default="strip", help="what to draw (default %(default)s)")
    parser.add_argument("--out", default=None, help="output path (default: FILE with .png or .gif)")
    parser.add_argument("--frames", type=_positive, default=6, help="frames in a strip (default %(default)s)")
    parser.add_argument("--size", type=_positive, default=None, help="frame side in pixels (default per mode)")
    parser.add_argument("--fps", type=float, default=None, help="GIF frames per second (default 1 / dt)")
    args = parser.parse_args(argv)
    source = Path(args.file)
    out = Path(args.out) if args.out else source.with_name(source.name.split(".mcap")[0] + SUFFIXES[args.mode])
    try:
        episode = read_episode(source)
    except Exception as err:  # a truncated or foreign file: say so in one line
        print(f"mcap_to_png: cannot read {source}: {type(err).__name__}: {err}", file=sys.stderr)
        return 1
    out.parent.mkdir(parents=True, exist_ok=True)
    if args.mode == "strip":
        steps = render_strip(episode, out, frames=args.frames, size_px=args.size or 256)
        print(f"wrote {out} (steps {', '.join(map(str, steps))})")
    elif args.mode == "gif":
        count = render_gif(episode, out, size_px=args.size or 384, fps=args.fps)
        print(f"wrote {out} ({count} frames)")
    else:
        render_episode_trajectory(episode, out, size_px=args.size or 768)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
