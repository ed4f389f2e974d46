"""A curriculum run's evaluation success against updates (or env steps), stage by stage (``encircle plot``).

Draws success and collision-free success (%) at every evaluation (greedy, or sampled under
``evaluation.explore``; the axis says which), a vertical line where each stage ended, each stage's task
above it ("n=3", with "v=0.4" when the target moves and "m=2" when the obstacle count changes), and the
pass threshold as a dashed line. The PNG is written atomically (a temporary file, then ``os.replace``).

It reads the run's files only (:mod:`~rllib_encircle.reports.run_log`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rllib_encircle.reports.run_log import (
    ResultsError,
    StageRow,
    env_steps_of,
    eval_points,
    find_trials,
    load_trial,
    stage_summary,
    warn,
)

X_AXES = ("updates", "env_steps")


def stage_label(stage: StageRow, show_speed: bool, show_obstacles: bool) -> str:
    """The task of a stage as a short label, e.g. ``"n=3"``, ``"n=3 v=0.4"`` or ``"n=3 m=2 v=0.4"``."""
    label = f"n={stage.n_robots}"
    if show_obstacles:
        label += f" m={stage.n_obstacles}"
    if show_speed:
        label += f" v={stage.target_speed:g}"
    return label


def plot_trial(rows: list[dict[str, Any]], out: str | Path, x: str = "updates", title: str = "") -> Path:
    """Draw one trial's evaluation curve and stage boundaries to a PNG, atomically.

    Args:
        rows: result dicts as returned by :func:`~rllib_encircle.reports.run_log.load_trial`.
        out: the PNG path; its folder must exist.
        x: ``"updates"`` (training iterations, the paper's UN) or ``"env_steps"``.
        title: the figure title.

    Returns:
        ``out`` as a Path.
    """
    if x not in X_AXES:
        raise ValueError(f"x must be one of {X_AXES}, got {x!r}")
    # Lazy: matplotlib takes a second or more to import, which error paths and ``encircle --help`` need not pay.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    out = Path(out)
    stages = stage_summary(rows)
    points = eval_points(rows)
    scale = 1.0 if x == "updates" else 1e-3  # env steps in thousands

    def pos(iteration: int, env_steps: int) -> float:
        return scale * (iteration if x == "updates" else env_steps)

    fig = Figure(figsize=(9, 4.8), dpi=120)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    xs = [pos(p.iteration, p.env_steps) for p in points]
    mode = "sampled" if any(p.explore for p in points) else "greedy"
    ax.plot(xs, [100 * p.success for p in points], "-o", ms=3, color="tab:blue", label=f"{mode} success")
    free = [
        (xv, 100 * p.collision_free_success)
        for xv, p in zip(xs, points, strict=True)
        if p.collision_free_success is not None
    ]
    if free:
        ax.plot(*zip(*free, strict=True), "-s", ms=2.5, lw=1, color="tab:green", label="collision-free success")
    passes = [(xv, 100 * p.success) for xv, p in zip(xs, points, strict=True) if p.passed]
    if passes:
        ax.plot(*zip(*passes, strict=True), "*", ms=10, color="tab:orange", label="stage passed")

    drops = [r for r in rows if (r.get("curriculum") or {}).get("lr_lowered")]
    for i, r in enumerate(drops):
        ax.axvline(
            pos(int(r["training_iteration"]), env_steps_of(r)),
            color="tab:purple",
            ls=":",
            lw=1.2,
            label=None if i else "learning rate lowered (plateau)",
        )

    show_speed = any(s.target_speed != 0 for s in stages)
    show_obstacles = len({s.n_obstacles for s in stages}) > 1
    thresholds_drawn = False
    for s in stages:
        # A stage spans (end of the previous stage, end of this one]; the first starts where the run starts.
        if x == "updates":
            start, end = s.last_iteration - s.updates, s.last_iteration
        else:
            start, end = s.start_env_steps, s.end_env_steps
        left, right = scale * start, scale * end
        ax.axvline(right, color="grey", lw=0.8)
        if s.threshold is not None:
            label = "_nolegend_" if thresholds_drawn else f"pass threshold ({s.metric.replace('_', ' ')})"
            ax.hlines(100 * s.threshold, left, right, colors="red", linestyles="--", lw=1, label=label)
            thresholds_drawn = True
        ax.text(
            (left + right) / 2,
            1.01,
            stage_label(s, show_speed, show_obstacles),
            ha="center",
            va="bottom",
            fontsize=7,
            rotation=90 if len(stages) > 8 else 0,
            transform=ax.get_xaxis_transform(),  # x in data, y in axes fractions: just above the plot
        )
    ax.set_xlabel("updates (UN)" if x == "updates" else "env steps (thousands)")
    ax.set_ylabel(f"{mode} evaluation success (%)")
    ax.set_ylim(-2, 102)  # room for markers at 0 and 100 %
    if stages:
        first = stages[0]
        start = first.last_iteration - first.updates if x == "updates" else first.start_env_steps
        ax.set_xlim(left=scale * start)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title, fontsize=9, pad=70 if len(stages) > 8 else 18)  # above the stage labels
    fig.tight_layout()
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp.png")
    try:
        fig.savefig(tmp, format="png")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def output_path(trial: Path, out: Path | None, several: bool) -> Path:
    """Where a trial's PNG goes: ``out`` (with ``_TRIAL`` added to the stem when there are several trials),
    else ``TRIAL_DIR/curriculum.png``."""
    if out is None:
        return trial / "curriculum.png"
    return out.with_name(f"{out.stem}_{trial.name}{out.suffix or '.png'}") if several else out


def plot_run(
    run_dir: str | Path, out: str | Path | None = None, x: str = "updates", trial: str | None = None
) -> list[Path]:
    """Draw each trial of a run to its PNG (:func:`output_path`), atomically.

    Args:
        run_dir: a Tune trial directory (holds ``result.json``) or an experiment directory of trials.
        out: the PNG (with several trials, the trial's name is added to its stem); default
            ``TRIAL_DIR/curriculum.png``.
        x: ``"updates"`` or ``"env_steps"``.
        trial: only the trials whose folder name contains this text.

    Returns:
        The PNGs written.

    Raises:
        ResultsError: nothing to draw (no such folder, no trial, no trial of that name or with results),
            or the folder of ``out`` does not exist; a trial that does not read among several is skipped
            with a warning on stderr.
    """
    trials = find_trials(run_dir)
    if trial is not None:
        trials = [t for t in trials if trial in t.name]
        if not trials:
            raise ResultsError(f"no trial in {run_dir} has {trial!r} in its name")
    written = []
    for folder in trials:
        try:
            rows = load_trial(folder)
        except ResultsError as err:
            if len(trials) == 1:
                raise
            warn(f"skipping trial {folder.name}: {err}")
            continue
        png = output_path(folder, None if out is None else Path(out), several=len(trials) > 1)
        if not png.parent.is_dir():
            raise ResultsError(f"the folder of --out {png} does not exist")
        written.append(plot_trial(rows, png, x=x, title=folder.name))
    if not written:
        raise ResultsError(f"no trial in {run_dir} has results to plot")
    return written
