"""A whole recipe, phase after phase, in one run folder; resumable after a kill at any phase.

Layout of ``RUN_DIR``::

    recipe.json            the resolved recipe (every phase's full config): what --resume runs
    PHASE/                 one folder per phase, in the recipe's order:
        config.json, trial_<id>/ ...   a train phase: a Tune run (:mod:`rllib_encircle.training.tune_run`)
        module/                        an imitate phase: the cloned module dir
        phase.json                     written when the phase is done: the module it hands on, its figures
    table.md               the recipe's table beside the paper's, written (and printed) at the end

A phase with ``phase.json`` is done and is skipped on resume; a train phase with Tune state resumes from
its last checkpoint; an imitate phase, or a train phase killed before Tune saved anything, starts again.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ray import tune

from rllib_encircle.offline.imitation import imitate, starting_policy
from rllib_encircle.reports.paper import TITLES, paper_cell
from rllib_encircle.training import tune_run
from rllib_encircle.training.recipe import (
    ImitatePhase,
    Recipe,
    TrainPhase,
    check_restores,
    recipe_from_dict,
    resolve_restore,
)

RECIPE_FILE = "recipe.json"
PHASE_FILE = "phase.json"
TABLE_FILE = "table.md"
IMITATION_MODULE = "module"


def is_recipe_run(run_dir: str | Path) -> bool:
    """True when ``run_dir`` is a run folder of :func:`run_recipe`."""
    return (Path(run_dir) / RECIPE_FILE).is_file()


def run_recipe(
    recipe: Recipe,
    run_dir: str | Path,
    *,
    use_wandb: bool = False,
    address: str | None = None,
    verbose: bool = True,
) -> list[dict[str, Any]]:
    """Start ``recipe`` in the new run folder ``run_dir`` and run every phase (see the module docstring).

    Returns:
        One record per phase (its ``phase.json``).

    Raises:
        FileExistsError: ``run_dir`` already holds a run (resume it instead).
        RecipeError: a phase's module to restore is missing.
    """
    run_dir = Path(run_dir).resolve()
    if (run_dir / RECIPE_FILE).exists():
        raise FileExistsError(f"{run_dir} already holds a run: resume it with --resume {run_dir}")
    check_restores(recipe)
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_json(run_dir / RECIPE_FILE, recipe.to_dict())
    return _run_phases(recipe, run_dir, use_wandb=use_wandb, address=address, verbose=verbose)


def resume_recipe(
    run_dir: str | Path, *, use_wandb: bool = False, address: str | None = None, verbose: bool = True
) -> list[dict[str, Any]]:
    """Continue a recipe run killed or stopped before its end: done phases are skipped, the phase it was in
    resumes (see the module docstring).

    Raises:
        FileNotFoundError: ``run_dir`` is not a recipe run folder.
        RecipeError: its ``recipe.json`` is not readable.
    """
    run_dir = Path(run_dir).resolve()
    if not is_recipe_run(run_dir):
        raise FileNotFoundError(f"{run_dir} is not a run folder of `encircle train` (no {RECIPE_FILE})")
    recipe = recipe_from_dict(json.loads((run_dir / RECIPE_FILE).read_text(encoding="utf-8")))
    return _run_phases(recipe, run_dir, use_wandb=use_wandb, address=address, verbose=verbose)


def _run_phases(
    recipe: Recipe, run_dir: Path, *, use_wandb: bool, address: str | None, verbose: bool
) -> list[dict[str, Any]]:
    say: Callable[[str], None] = (lambda line: print(line, flush=True)) if verbose else (lambda line: None)
    records: list[dict[str, Any]] = []
    previous: str | None = None
    for number, phase in enumerate(recipe.phases, start=1):
        folder = run_dir / phase.name
        done = folder / PHASE_FILE
        if done.is_file():
            record = json.loads(done.read_text(encoding="utf-8"))
            say(f"phase {number}/{len(recipe.phases)} {phase.name}: done before, module {record['module']}")
        else:
            start = resolve_restore(phase.restore, previous, phase.name)
            say(f"phase {number}/{len(recipe.phases)} {phase.name} ({phase.kind}), from {start or 'fresh weights'}")
            if isinstance(phase, ImitatePhase):
                record = _imitate_phase(phase, folder, start, say)
            else:
                record = _train_phase(phase, run_dir, start, use_wandb=use_wandb, address=address, verbose=verbose)
            _write_json(done, record)
        records.append(record)
        previous = record["module"]
    table = format_recipe_table(recipe, records)
    (run_dir / TABLE_FILE).write_text(table + "\n", encoding="utf-8")
    say(table)
    say(f"run: {run_dir}\nmodule: {previous}")
    return records


def _imitate_phase(phase: ImitatePhase, folder: Path, start: str | None, say: Callable[[str], None]) -> dict[str, Any]:
    """Clone the controller into ``folder/module`` (a killed clone starts again)."""
    init = starting_policy(phase.params.env, start) if start is not None else None
    out = folder / IMITATION_MODULE
    t0 = time.perf_counter()
    summary = imitate(phase.params, out, log=say, init=init)
    last = summary["rounds"][-1]
    return {"phase": phase.name, "kind": phase.kind, "module": str(out), "agreement": last["agreement"],
            "rows": last["rows"], "minutes": round((time.perf_counter() - t0) / 60.0, 2)}  # fmt: skip


def _train_phase(
    phase: TrainPhase, run_dir: Path, start: str | None, *, use_wandb: bool, address: str | None, verbose: bool
) -> dict[str, Any]:
    """Run (or resume) the phase under Tune; its record names the module it hands on."""
    folder = run_dir / phase.name
    if (folder / tune_run.CONFIG_FILE).is_file() and tune.Tuner.can_restore(str(folder)):
        outcome = tune_run.resume(folder, use_wandb=use_wandb, address=address, verbose=verbose)
    else:
        if folder.exists():  # killed before Tune saved its state: nothing to continue
            shutil.rmtree(folder)
        outcome = tune_run.run(
            phase.config, run_dir, phase.name, use_wandb=use_wandb, address=address, restore=start, verbose=verbose
        )
    test = outcome.final_test or {}
    module: str | None = str(outcome.checkpoint) if outcome.checkpoint is not None else None
    if phase.keep == "best" and test.get("best_module"):
        module = test["best_module"]["checkpoint"]
        test = {**test["best_module"], "kept": "best"}
    if module is None:
        raise RuntimeError(f"phase {phase.name}: training saved no checkpoint")
    last = outcome.last
    return {
        "phase": phase.name,
        "kind": phase.kind,
        "module": module,
        "updates": last.get("iteration"),
        "env_steps": last.get("env_steps"),
        "minutes": round(float(last.get("time_s") or 0.0) / 60.0, 2),
        "stage": last.get("curriculum_stage"),
        "test": {k: v for k, v in test.items() if k != "greedy"},
        "trial_dir": str(outcome.trial_dir),
    }


def format_recipe_table(recipe: Recipe, records: list[dict[str, Any]]) -> str:
    """The recipe's phases as a Markdown table: updates, env steps, minutes and each train phase's final
    test (collision-free S% first, S%, MPR, MEL) beside the paper's S% on that task."""
    paper = recipe.paper
    title = f"{recipe.title or recipe.source}" + (f" (beside the paper's {TITLES[paper]})" if paper else "")
    lines = [
        f"### {title}",
        "",
        "| phase | task of the test | updates | env steps | minutes | CF S% | S% | MPR | MEL | paper S% |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    total_steps, total_minutes = 0, 0.0
    for record in records:
        total_minutes += float(record.get("minutes") or 0.0)
        if record["kind"] == "imitate":
            agreement = 100 * float(record.get("agreement", 0.0))
            lines.append(f"| {record['phase']} (imitate: {agreement:.1f} % agreement, {record.get('rows', 0)} rows) "
                         f"| – | – | – | {record.get('minutes', 0):.1f} | – | – | – | – | – |")  # fmt: skip
            continue
        total_steps += int(record.get("env_steps") or 0)
        t = record.get("test") or {}
        if t:
            task = f"n = {t['n_robots']}, m = {t['n_obstacles']}, v_T = {t['target_speed']:g}"
            ref = paper_cell(paper, t["n_robots"], t["n_obstacles"], t["target_speed"]) if paper else None
            figures = (
                f"{100 * t['collision_free_success']:.1f} | {100 * t['success']:.1f} | {t['mpr']:.3f} | "
                f"{'–' if t.get('mel') is None else format(t['mel'], '.2f')} | {'–' if ref is None else ref}"
            )
        else:
            task, figures = "(no final test)", "– | – | – | – | –"
        kept = " (kept best)" if t.get("kept") == "best" else ""
        lines.append(
            f"| {record['phase']}{kept} | {task} | {record.get('updates')} | {int(record.get('env_steps') or 0):,} | "
            f"{float(record.get('minutes') or 0.0):.1f} | {figures} |"
        )
    lines.append(f"| all | | | {total_steps:,} | {total_minutes:.1f} | | | | | |")
    return "\n".join(lines)


def _write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (temp file, then rename)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
