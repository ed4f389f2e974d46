"""Plot greedy-evaluation success (and collision-free success) against env steps for training runs.

Reads each run's ``results.jsonl`` (written by ``encircle train``); runs given in order are drawn one
after the other on a common env-step axis, as a curriculum continued from checkpoint to checkpoint.

Example:
    python tools/plot_training.py runs/n2 runs/n3 --out docs/training_curve.png
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def read_rows(run: Path) -> list[dict]:
    """The iterations of one run that carry a greedy evaluation."""
    path = run / "results.jsonl"
    if not path.is_file():
        raise SystemExit(f"plot_training: {path} does not exist (is {run} an `encircle train --out` folder?)")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [r for r in rows if r.get("eval_success") is not None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=Path, help="run folders in curriculum order")
    parser.add_argument("--out", required=True, help="PNG to write")
    args = parser.parse_args()
    fig = Figure(figsize=(8, 4.5), dpi=120)
    ax = fig.add_subplot()
    offset = 0
    for run in args.runs:
        rows = read_rows(run)
        if not rows:
            continue
        n = int(rows[0].get("train_n_robots") or 0)
        steps = [(offset + r["env_steps"]) / 1e3 for r in rows]
        ax.plot(steps, [100 * r["eval_success"] for r in rows], "-o", ms=3, label=f"{run.name}: n = {n} success")
        free = [100 * (r.get("eval_collision_free_success") or 0.0) for r in rows]
        ax.plot(steps, free, "--", lw=1, label=f"{run.name}: collision-free")
        offset += rows[-1]["env_steps"]
        ax.axvline(offset / 1e3, color="grey", lw=0.5)
    ax.axhline(90, color="red", lw=0.8, ls=":", label="90 % bar")
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("greedy evaluation success (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    FigureCanvasAgg(fig)
    tmp = f"{args.out}.tmp.png"
    fig.savefig(tmp)
    os.replace(tmp, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
