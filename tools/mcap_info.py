"""Validate episode MCAP files and print an overview of each; exit 1 if any is bad or incomplete.

Checks every file: MCAP magic, chunk, data-section and summary CRCs, a summary with statistics and
chunk/message indexes that agree with the data, the expected topics, schemas and encodings, that
every message decodes, that log times increase as step * dt, message counts against the outcome,
and the episode/config/outcome metadata. A ``.mcap.part`` file, or one whose outcome says
``interrupted``/``closed_early``, is reported INCOMPLETE; a file cut short (no footer) is BAD.

Example:
    python tools/mcap_info.py runs/rollouts/*.mcap
"""

from __future__ import annotations

import argparse
import sys

from rllib_encircle.episode_log.check import check_file, format_report


def main(argv: list[str] | None = None) -> int:
    """Check each FILE, print its report; return 0 only if every file is a complete, valid episode."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("files", nargs="+", metavar="FILE", help="episode files (.mcap or .mcap.part)")
    parser.add_argument("--quiet", action="store_true", help="print only the status line of each file")
    args = parser.parse_args(argv)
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


if __name__ == "__main__":
    sys.exit(main())
