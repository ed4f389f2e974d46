"""Training under ``ray.tune.Tuner``: the curriculum runs (``tune_configs/*.yaml``), resumable, with W&B.

Layout of a run, ``RUN_DIR = STORAGE/NAME``::

    config.json                 the TrainConfig of the run (resume reads it back)
    tuner.pkl, experiment_state-*.json     Tune's own state (``Tuner.restore``)
    trial_<id>/result.json      one JSON line per update (Tune's: the source of truth for the tools)
    trial_<id>/progress.csv     the same, flattened
    trial_<id>/checkpoint_*/    algorithm checkpoints, curriculum state included (the last two kept)
    trial_<id>/final_test.json  {"test": {...}}: final test of the last checkpoint on its stage's task (with
                                ``curriculum.keep_best``, ``test.best_module``: that of the stage's best module)
    trial_<id>/episodes/        recorded greedy episodes (MCAP)
    trial_<id>/stages/          the module of every passed stage
    trial_<id>/stages/best/     each stage's best-evaluated module (``curriculum.keep_best``)
    trial_<id>/wandb/           W&B files when ``--wandb`` runs offline

The trainable writes ``episodes/`` and ``stages/`` into its working dir and copies each finished file or
folder to the trial dir at once (:mod:`rllib_encircle.training.persist`). Tune's own periodic sync of the
working dir is off: it would copy the same files again, in place, every 300 s, and a kill during that copy
could truncate one.

The run stops when the curriculum's last stage passes, or at a ``stop`` limit, whichever is first. Tune
saves a checkpoint every ``checkpoint_interval`` updates and at the end; a run killed at any point resumes
with :func:`resume` from its last complete checkpoint, at the curriculum stage that checkpoint holds. The
updates after that checkpoint run again; their old lines leave ``result.json`` and ``progress.csv``
(:mod:`~rllib_encircle.training.result_rewind`), and the first result after the restore carries the digests
of the weights and optimizer moments it continued from (``restored``).

"Last checkpoint" is the last one in Tune's experiment state (``experiment_state-*.json``), which Tune
writes, and copies with the trial's result files into the run folder, at most every 10 s by default
(``TUNE_GLOBAL_CHECKPOINT_S`` sets the period): a run killed within that time after a checkpoint resumes
from the one before it, or from the start if it had none. Writing it more often copies the result files
more often, and a kill during a copy cuts the run folder's ``result.json`` short.
"""

from __future__ import annotations

import json
import netrc
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

from ray import tune
from ray.air.integrations.wandb import WandbLoggerCallback

from rllib_encircle import cpu_waiting
from rllib_encircle.policies.learned import SampledPolicy, find_module_dir, load_policy
from rllib_encircle.training import rehearsal
from rllib_encircle.training.algorithm import EncirclePPO, WarmStartPPO
from rllib_encircle.training.config import StopParams, TrainConfig
from rllib_encircle.training.curriculum import CURRICULUM_KEY, STAGE_CONFIG, policy_figures, stage_module_path
from rllib_encircle.training.ppo_config import build_ppo_config
from rllib_encircle.training.progress import FINAL_TEST_ROUND, format_row, summarize
from rllib_encircle.training.recording import eval_round_seed
from rllib_encircle.training.result_rewind import RewindResultFiles

CONFIG_FILE = "config.json"
WARM_START_FILE = "warm_start.json"
"""Written when a run starts from other module weights (``restore``): resume rebuilds the same trainable."""
FINAL_TEST_FILE = "final_test.json"
WANDB_PROJECT = "rllib-encircle"
"""The W&B project unless ``WANDB_PROJECT`` names another (``WANDB_ENTITY`` picks the team or user)."""
KEEP_CHECKPOINTS = 2
CLUSTER_TRIAL_RETRIES = 3
"""On a cluster (``address``), times Tune restarts a trial that failed (its node lost) from its last
checkpoint. A local run has none: there a failure is a bug or a Ctrl-C, and ``--resume`` continues it."""


@dataclass
class TuneOutcome:
    """What a Tune run leaves behind.

    Attributes:
        run_dir: the experiment dir (``STORAGE/NAME``).
        trial_dir: the trial's dir (result.json, checkpoints).
        checkpoint: the last checkpoint, None if none was saved.
        last: the last result's :func:`~rllib_encircle.training.trainer.summarize` row.
        final_test: the final test's figures (``final_test.json``'s ``test``), None if not run.
    """

    run_dir: Path
    trial_dir: Path
    checkpoint: Path | None
    last: dict[str, Any]
    final_test: dict[str, Any] | None


class TrainingInterrupted(KeyboardInterrupt):
    """Tune returned before the run reached its end (Ctrl-C: Tune saves its state and stops the trial): nothing is
    marked finished and no final test runs, so ``encircle train --resume`` continues where it stopped."""


class EncircleStopper(tune.Stopper):
    """Stop a trial when its curriculum is done or a :class:`StopParams` limit is reached."""

    def __init__(self, stop: StopParams) -> None:
        self.stop = stop

    def __call__(self, trial_id: str, result: dict[str, Any]) -> bool:
        if (result.get(CURRICULUM_KEY) or {}).get("done"):
            return True
        stop = self.stop
        env_steps = (result.get("env_runners") or {}).get("num_env_steps_sampled_lifetime", 0) or 0
        if stop.env_steps is not None and env_steps >= stop.env_steps:
            return True
        if stop.minutes is not None and float(result.get("time_total_s", 0.0)) >= 60.0 * stop.minutes:
            return True
        return stop.iterations is not None and int(result.get("training_iteration", 0)) >= stop.iterations

    def stop_all(self) -> bool:
        return False


class ConsoleProgress(tune.Callback):
    """One line per update on the driver: stage, iteration, env steps, success, MPR, length, speed, time."""

    def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict[str, Any], **info: Any) -> None:
        row = summarize(result, float(result.get("time_this_iter_s", 0.0)), float(result.get("time_total_s", 0.0)))
        curriculum = result.get(CURRICULUM_KEY) or {}
        extra = ""
        if curriculum:
            c = curriculum
            extra = f"  n={c['n_robots']} v={c['target_speed']:g} upd {c['updates_in_stage']}"
            if int(c.get("consecutive", 1)) > 1 and result.get("eval"):
                extra += f"  in a row {c['evals_in_row']}/{c['consecutive']}"
            best = c.get("best_module")
            if best and result.get("eval") and best["iteration"] == int(result.get("training_iteration", -1)):
                extra += "  best of stage, kept"
            if c.get("lr_lowered"):
                extra += f"  lr -> {c['lr']:.1e} (no new best in {c['plateau_patience']} evaluations)"
            if curriculum.get("passed"):
                extra += "  PASSED"
            elif curriculum.get("budget_spent"):
                extra += "  BUDGET SPENT (not passed)"
            if curriculum.get("done"):
                extra += "  (curriculum done)"
        print(format_row(row) + extra, flush=True)


def trial_dirname(trial: Any) -> str:
    """Trial folders named ``trial_<id>`` (Tune's default name is long and holds the date)."""
    return f"trial_{trial.trial_id}"


def _tuner_pieces(cfg: TrainConfig, use_wandb: bool, name: str) -> tuple[Any, Any]:
    """The Tune RunConfig pieces shared by a new run and a resumed one: stopper and callbacks."""
    callbacks: list[Any] = [RewindResultFiles(), ConsoleProgress()]  # before Tune's loggers (it adds them last)
    if use_wandb:
        # The key is read by wandb itself (WANDB_API_KEY or `wandb login`): never passed, logged or written here.
        project = os.environ.get("WANDB_PROJECT") or WANDB_PROJECT
        entity = os.environ.get("WANDB_ENTITY") or None
        callbacks.append(WandbLoggerCallback(project=project, entity=entity, group=name, log_config=True))
    return EncircleStopper(cfg.stop), callbacks


def wandb_credentials() -> bool:
    """True when wandb can log in: ``WANDB_API_KEY`` is set, or ``wandb login`` stored a key in the netrc file
    (``NETRC``, else ``~/.netrc``, else ``~/_netrc``) for the W&B host (``WANDB_BASE_URL``, default api.wandb.ai).

    The file is read as wandb reads it: by its path, so a ``~/.netrc`` that others may read still counts
    (Python's ``netrc`` refuses that one when asked for the default file); the machine is ``host:port``, as
    wandb writes it for a server with a port, or the bare host, as older wandb wrote it.
    """
    if os.environ.get("WANDB_API_KEY"):
        return True
    url = urlparse(os.environ.get("WANDB_BASE_URL") or "https://api.wandb.ai")
    homes = (os.path.expanduser("~/.netrc"), os.path.expanduser("~/_netrc"))
    path = os.environ.get("NETRC") or next((p for p in homes if os.path.exists(p)), None)
    if path is None:
        return False
    try:
        machines = netrc.netrc(path)
    except (OSError, netrc.NetrcParseError):
        return False
    for machine in dict.fromkeys(name for name in (url.netloc, url.hostname) if name):
        entry = machines.authenticators(machine)
        if entry and entry[2]:
            return True
    return False


def prepare_wandb() -> str:
    """Choose W&B's mode before Ray starts (workers inherit it): online with credentials, else offline.

    Returns:
        "online" or "offline" (or the user's own ``WANDB_MODE``).
    """
    if not wandb_credentials() and os.environ.get("WANDB_MODE") not in ("offline", "disabled"):
        os.environ["WANDB_MODE"] = "offline"
    return os.environ.get("WANDB_MODE", "online")


def _init_ray(address: str | None) -> bool:
    """Start or join Ray; True if this call started it (and the caller shuts it down).

    The job's workers get :func:`~rllib_encircle.cpu_waiting.training_worker_env`: the trial that learns
    lets its torch threads spin between ops, which halved a minibatch's time here.
    """
    import ray

    if ray.is_initialized():
        return False
    runtime_env = {"env_vars": cpu_waiting.training_worker_env()}
    if address is None:  # never a stray cluster
        ray.init(address="local", include_dashboard=False, log_to_driver=False, runtime_env=runtime_env)
    else:
        ray.init(address=address, log_to_driver=False, runtime_env=runtime_env)
    return True


def run(
    cfg: TrainConfig,
    storage: str | Path,
    name: str,
    *,
    use_wandb: bool = False,
    address: str | None = None,
    restore: str | Path | None = None,
    verbose: bool = True,
) -> TuneOutcome:
    """Run the curriculum of ``cfg`` under ``tune.Tuner`` in ``storage/name`` (see the module docstring).

    Args:
        cfg: the training configuration.
        storage: Tune's storage path (a local folder).
        name: the experiment name (folder under ``storage``); it must not hold a run already.
        use_wandb: log to W&B (offline without credentials: :func:`wandb_credentials`).
        address: a Ray cluster to join ("auto" or HOST:PORT); None starts Ray here.
        restore: module weights to start from (an algorithm checkpoint or module dir); the task is cfg's.
        verbose: one console line per update.

    Raises:
        FileExistsError: ``storage/name`` already holds a run (resume it instead).
    """
    run_dir = Path(storage).resolve() / name
    if (run_dir / CONFIG_FILE).exists():
        raise FileExistsError(f"{run_dir} already holds a run: resume it with --resume {run_dir}, or pick --name")
    run_dir.mkdir(parents=True, exist_ok=True)
    _write_json(run_dir / CONFIG_FILE, cfg.to_dict())
    if restore is not None:
        _write_json(run_dir / WARM_START_FILE, {"module_dir": str(_module_dir(restore))})
    if use_wandb:
        _say_wandb_mode(prepare_wandb(), verbose)
    started = _init_ray(address)
    try:
        ppo_config = build_ppo_config(cfg)
        trainable = _trainable(restore)
        stopper, callbacks = _tuner_pieces(cfg, use_wandb, name)
        tuner = tune.Tuner(
            trainable,
            param_space=ppo_config,  # type: ignore[arg-type]  # Tune takes an AlgorithmConfig, though hinted dict
            tune_config=tune.TuneConfig(trial_dirname_creator=trial_dirname, reuse_actors=False),
            run_config=tune.RunConfig(
                name=name,
                storage_path=str(Path(storage).resolve()),
                stop=stopper,
                callbacks=callbacks,
                verbose=0,
                checkpoint_config=tune.CheckpointConfig(
                    checkpoint_frequency=cfg.checkpoint_interval,
                    checkpoint_at_end=True,
                    num_to_keep=KEEP_CHECKPOINTS,
                ),
                sync_config=tune.SyncConfig(sync_artifacts=False),  # persist.py copies each file at once
                failure_config=tune.FailureConfig(max_failures=0 if address is None else CLUSTER_TRIAL_RETRIES),
            ),
        )
        return _finish(tuner.fit(), run_dir, cfg, verbose)
    finally:
        if started:
            import ray

            ray.shutdown()


def resume(
    run_dir: str | Path, *, use_wandb: bool = False, address: str | None = None, verbose: bool = True
) -> TuneOutcome:
    """Continue a run killed or stopped before its end, from its last complete checkpoint.

    The curriculum stage, the update count and the optimizer state come from that checkpoint; updates
    after it are run again.

    Raises:
        FileNotFoundError: ``run_dir`` is not a run folder.
    """
    run_dir = Path(run_dir).resolve()
    if not (run_dir / CONFIG_FILE).is_file() or not tune.Tuner.can_restore(str(run_dir)):
        raise FileNotFoundError(f"{run_dir} is not a run folder of `encircle train` (no {CONFIG_FILE} / tuner.pkl)")
    cfg = TrainConfig.from_dict(json.loads((run_dir / CONFIG_FILE).read_text(encoding="utf-8")))
    if use_wandb:
        _say_wandb_mode(prepare_wandb(), verbose)
    started = _init_ray(address)
    try:
        rehearsal.register()  # the env registry lives in the Ray session: register again before restoring
        warm = run_dir / WARM_START_FILE
        restore = json.loads(warm.read_text(encoding="utf-8"))["module_dir"] if warm.is_file() else None
        tuner = tune.Tuner.restore(
            str(run_dir), trainable=_trainable(restore), resume_unfinished=True, resume_errored=True
        )
        return _finish(tuner.fit(), run_dir, cfg, verbose)
    finally:
        if started:
            import ray

            ray.shutdown()


def _trainable(restore: str | Path | None) -> Any:
    """EncirclePPO, or WarmStartPPO bound to the module weights of ``restore``."""
    if restore is None:
        return EncirclePPO
    return tune.with_parameters(WarmStartPPO, warm_start=str(_module_dir(restore)))


def _module_dir(restore: str | Path) -> Path:
    return find_module_dir(restore).resolve()


def _finish(results: Any, run_dir: Path, cfg: TrainConfig, verbose: bool) -> TuneOutcome:
    """Raise a trial's error (or :class:`TrainingInterrupted` when it stopped before its end), else run the final test
    of its last checkpoint and write final_test.json."""
    result = results[0]
    if result.error is not None:
        raise RuntimeError(f"training failed: {result.error}") from result.error
    trial_dir = Path(result.path)
    metrics = result.metrics or {}
    if not EncircleStopper(cfg.stop)("", metrics):  # a finished run's last result meets its stop rule
        raise TrainingInterrupted(
            f"{run_dir} stopped after {metrics.get('training_iteration', 0)} updates, before its end"
        )
    last = summarize(metrics, float(metrics.get("time_this_iter_s", 0.0)), float(metrics.get("time_total_s", 0.0)))
    checkpoint = Path(result.checkpoint.path) if result.checkpoint is not None else None
    final = None
    if checkpoint is not None and cfg.evaluation.final_episodes:
        stage = int((metrics.get(CURRICULUM_KEY) or {}).get("stage", 0))
        final = final_test(checkpoint, cfg, stage)
        best = best_module_test(trial_dir, cfg, stage) if cfg.curriculum.keep_best else None
        if best is not None:
            final["best_module"] = best
        _write_json(trial_dir / FINAL_TEST_FILE, {"test": final})
        if verbose:
            print(
                f"final test ({final['episodes']} episodes, n={final['n_robots']} m={final['n_obstacles']} "
                f"v={final['target_speed']:g}, {'sampled' if final['explore'] else 'greedy'}): "
                f"{_test_figures(final)}",
                flush=True,
            )
            if "greedy" in final:
                print(f"final test, greedy: {_test_figures(final['greedy'])}", flush=True)
            if best is not None:
                print(
                    f"final test of the stage's best-evaluated module (update {best['updates']} of the stage, "
                    f"evaluation {100 * best['evaluation']:.1f} %, the same episodes): {_test_figures(best)}",
                    flush=True,
                )
    if verbose:
        print(f"run: {run_dir}\ntrial: {trial_dir}\ncheckpoint: {checkpoint}", flush=True)
    return TuneOutcome(run_dir, trial_dir, checkpoint, last, final)


def _test_figures(figures: dict[str, Any]) -> str:
    return (
        f"S%={100 * figures['success']:.1f} CF%={100 * figures['collision_free_success']:.1f} "
        f"MPR={figures['mpr']:.3f} MEL={'–' if figures['mel'] is None else format(figures['mel'], '.2f')}"
    )


def final_test(checkpoint: str | Path, cfg: TrainConfig, stage: int) -> dict[str, Any]:
    """The paper's final test: ``evaluation.final_episodes`` episodes of the stage's task, a new seed.

    Loads the module from the checkpoint (no Ray needed) and runs the batched simulator. Actions are
    greedy unless ``evaluation.explore``; then they are sampled, and ``greedy`` holds the greedy figures
    of the same episodes, the paper's rule.
    """
    envs = cfg.stage_envs()
    env = envs[min(stage, len(envs) - 1)]
    seed = eval_round_seed(cfg.seed, FINAL_TEST_ROUND)
    greedy = load_policy(checkpoint)
    episodes = cfg.evaluation.final_episodes
    task = {"n_robots": env.n_robots, "n_obstacles": env.n_obstacles, "target_speed": env.target_speed}
    where = {"stage": stage, **task, "checkpoint": str(checkpoint)}
    if not cfg.evaluation.explore:
        return {**policy_figures(greedy, env, episodes, seed), "explore": False, **where}
    sampled = policy_figures(SampledPolicy(greedy, seed=seed), env, episodes, seed)
    return {**sampled, "explore": True, "greedy": policy_figures(greedy, env, episodes, seed), **where}


def best_module_test(trial_dir: Path, cfg: TrainConfig, stage: int) -> dict[str, Any] | None:
    """:func:`final_test` of the stage's best-evaluated module (``stages/best/``, ``curriculum.keep_best``).

    Returns:
        Its figures, plus ``iteration`` and ``updates`` (when that evaluation ran) and ``evaluation`` (its
        ``curriculum.metric`` there); None when the stage has no best module (no evaluation ran in it).
    """
    envs = cfg.stage_envs()
    folder = trial_dir / stage_module_path(stage, envs[min(stage, len(envs) - 1)], best=True)
    if not (folder / STAGE_CONFIG).is_file():
        return None
    best = json.loads((folder / STAGE_CONFIG).read_text(encoding="utf-8"))["best"]
    figures = final_test(folder, cfg, stage)
    return {**figures, "iteration": best["iteration"], "updates": best["updates"], "evaluation": best["figure"]}


def _say_wandb_mode(mode: str, verbose: bool) -> None:
    if verbose and mode == "offline":
        print(
            "W&B: no credentials (WANDB_API_KEY or `wandb login`), logging offline; the run files go to "
            f"{os.environ['WANDB_DIR'] + '/wandb' if os.environ.get('WANDB_DIR') else 'TRIAL_DIR/wandb'}/offline-run-* "
            "(upload them later with `wandb sync DIR`)",
            file=sys.stderr,
            flush=True,
        )


def _write_json(path: Path, data: Any) -> None:
    """Write JSON atomically (temp file, then rename)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)
