"""After a restore, the trial's result files hold each update once: the lines of updates run again go.

Tune restores a trial from its last checkpoint and runs the updates after it again, but its loggers append
to ``result.json`` and ``progress.csv``, so the lines those updates wrote before the kill would stay beside
the new ones. :class:`RewindResultFiles` (a Tune callback placed before Tune's loggers, which it adds after
the user's callbacks) sees the first result after a restore (it carries
:data:`~rllib_encircle.training.algorithm.RESTORED_KEY`) and cuts both files back to the updates before it.
TensorBoard's event files are left as they are (a reader shows the last value of a repeated step).
"""

from __future__ import annotations

import csv
import json
import math
import os
from pathlib import Path
from typing import Any

from ray import tune

from rllib_encircle.training.algorithm import RESTORED_KEY

RESULT_FILE = "result.json"
PROGRESS_FILE = "progress.csv"
ITERATION = "training_iteration"


def rewind_result_files(trial_dir: str | Path, iteration: int) -> int:
    """Keep only the lines of updates before ``iteration`` in ``result.json`` and ``progress.csv``.

    The files are cut in place (Tune's loggers hold them open: a new file would not get their next lines).
    The lines to drop are the file's last ones, so the cut is one truncation. A line that does not parse
    (a write cut short by the kill) goes too.

    Args:
        trial_dir: the trial's folder.
        iteration: the update the restored trial runs first.

    Returns:
        How many lines of ``result.json`` were dropped.
    """
    folder = Path(trial_dir)
    dropped = 0
    results = folder / RESULT_FILE
    if results.is_file():
        lines = results.read_bytes().splitlines(keepends=True)
        kept = [line for line in lines if _json_iteration(line) < iteration]
        dropped = sum(1 for line in lines if line.strip()) - len(kept)
        _cut(results, lines, kept)
    progress = folder / PROGRESS_FILE
    if progress.is_file():
        lines = progress.read_bytes().splitlines(keepends=True)
        header = next(csv.reader([lines[0].decode("utf-8")]), []) if lines else []
        if ITERATION in header:
            column = header.index(ITERATION)
            kept = lines[:1] + [line for line in lines[1:] if _csv_iteration(line, column, len(header)) < iteration]
            _cut(progress, lines, kept)
    return dropped


def _json_iteration(line: bytes) -> float:
    """The update of a ``result.json`` line; infinity for one that does not parse."""
    try:
        row = json.loads(line)
        return int(row[ITERATION])
    except (ValueError, KeyError, TypeError):
        return math.inf


def _csv_iteration(line: bytes, column: int, width: int) -> float:
    row = next(csv.reader([line.decode("utf-8", errors="replace")]), [])
    return int(row[column]) if len(row) == width and row[column].isdigit() else math.inf


def _cut(path: Path, lines: list[bytes], kept: list[bytes]) -> None:
    """Leave ``kept`` in ``path``: one truncation when it is a prefix of ``lines``, else rewritten in place."""
    if kept == lines:
        return
    text = b"".join(kept)
    if kept == lines[: len(kept)]:
        os.truncate(path, len(text))
        return
    with path.open("r+b") as stream:
        stream.write(text)
        stream.truncate()


class RewindResultFiles(tune.Callback):
    """On the first result after a restore, cut the trial's result files back (:func:`rewind_result_files`).

    Tune's loggers keep their files open in append mode, so their next line lands at the new end.
    """

    def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict[str, Any], **info: Any) -> None:
        if RESTORED_KEY in result and trial.local_path:
            rewind_result_files(trial.local_path, int(result[ITERATION]))
