"""Training on a real two-node Ray cluster, and surviving an env runner killed with SIGKILL and a lost node.

The last test runs ``encircle train --address`` against a two-node cluster and kills parts of it. The first
two build the algorithm with ``build_ppo_config`` from a tiny ``TrainConfig`` (200 env steps per
update) and train it for real. The only addition to our config is an ``on_sample_end`` function that logs
each runner's sampled env steps under its node id (or pid): RLlib's own ``result["env_runners"]`` sums
over runners, so without it a test cannot tell which runner sampled what.

Each test gets its own Ray temp dir (``RAY_TMPDIR``): ``Cluster`` writes its address to
``<temp dir>/ray/ray_current_cluster``, where any plain ``ray.init()`` on this machine (another test run,
a training run) would otherwise find it and connect to this cluster instead of starting its own.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from rllib_encircle.training.config import TrainConfig
from rllib_encircle.training.ppo_config import build_ppo_config

BATCH = 200
"""Env steps per update (``ppo.train_batch_size_per_learner``)."""
TINY: dict[str, Any] = {
    "ppo": {"train_batch_size_per_learner": BATCH, "minibatch_size": 128, "num_epochs": 1},
    "evaluation": {"interval": 0},
    "record": {"enabled": False},
}
STEPS_KEY = "test_env_steps_by_sampler"
"""``result["env_runners"][STEPS_KEY][node id or pid]``: env steps that sampler returned this iteration."""
RESTORE_TIMEOUT_S = 150.0
"""Most seconds of training to wait for the killed runner to be back (~25 s here, under load)."""


def _steps_by_sampler(by: str) -> Callable[..., None]:
    """An ``on_sample_end`` function logging the env steps of each ``sample()`` under the runner's ``by``.

    Args:
        by: "node" (the runner's Ray node id) or "pid" (its process id).

    Returns:
        A closure (cloudpickle ships it by value, so the runners need not import this test module).
    """

    def on_sample_end(*, env_runner: Any, metrics_logger: Any, samples: list, **kwargs: Any) -> None:
        import os

        import ray

        who = ray.get_runtime_context().get_node_id() if by == "node" else str(os.getpid())
        steps = sum(episode.env_steps() for episode in samples)
        metrics_logger.log_value((STEPS_KEY, who), steps, reduce="sum")

    return on_sample_end


@contextlib.contextmanager
def _algorithm(runners: dict[str, Any], by: str) -> Iterator[Any]:
    """Our PPO algorithm (``build_ppo_config``) on TINY with the ``env_runners`` section ``runners``."""
    cfg = TrainConfig.from_dict({**TINY, "env_runners": runners})
    algo = build_ppo_config(cfg).callbacks(on_sample_end=_steps_by_sampler(by)).build_algo()
    try:
        yield algo
    finally:
        algo.stop()


def _sampled(result: dict[str, Any]) -> int:
    return int(result["env_runners"]["num_env_steps_sampled"])


def _runners(algo: Any) -> dict[int, tuple[int, str]]:
    """``{worker_index: (pid, actor id)}`` of every healthy remote runner (RLlib numbers them 1, 2, ...)."""

    def whoami(runner: Any) -> tuple[int, tuple[int, str]]:
        import os

        import ray

        return runner.worker_index, (os.getpid(), ray.get_runtime_context().get_actor_id())

    return dict(algo.env_runner_group.foreach_env_runner(whoami, local_env_runner=False))


def _process_gone(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


@pytest.fixture
def ray_tmpdir(monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """A private, short Ray temp dir (Unix socket paths inside it must stay under 108 bytes)."""
    path = Path(tempfile.mkdtemp(prefix="rt-", dir="/tmp"))
    monkeypatch.setenv("RAY_TMPDIR", str(path))
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)


@pytest.fixture
def two_node_cluster(ray_tmpdir: Path) -> Iterator[Any]:
    """A head node and one worker node, 1 CPU each (two raylets on this machine), with the driver connected."""
    import ray
    from ray.cluster_utils import Cluster

    cluster = Cluster()
    try:
        cluster.add_node(num_cpus=1, include_dashboard=False)
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        ray.init(address=cluster.address, log_to_driver=False)
        yield cluster
    finally:
        ray.shutdown()
        cluster.shutdown()


@pytest.fixture
def local_ray(ray_tmpdir: Path) -> Iterator[None]:
    """A fresh local Ray with 2 CPUs (``address="local"``: never attach to another instance)."""
    import ray

    try:
        ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
        yield
    finally:
        ray.shutdown()


def test_env_runners_sample_on_both_nodes_of_a_two_node_cluster(two_node_cluster: Any, ray_tmpdir: Path) -> None:
    import ray

    address_file = ray_tmpdir / "ray" / "ray_current_cluster"
    assert address_file.read_text() == two_node_cluster.address, "the cluster's address must stay in our temp dir"

    nodes = sorted(n["NodeID"] for n in ray.nodes() if n["Alive"])
    assert len(nodes) == 2, f"expected a head and a worker node, got {nodes}"
    assert ray.cluster_resources().get("CPU") == 2.0, ray.cluster_resources()
    runners = {"num_env_runners": 2, "num_envs_per_env_runner": 2, "num_cpus_per_env_runner": 1}
    with _algorithm(runners, by="node") as algo:
        group = algo.env_runner_group
        assert group.num_healthy_remote_workers() == 2
        # Each runner holds 1 CPU and the driver, which hosts the learner (num_learners=0), holds none
        # outside Tune: otherwise one of the two 1-CPU runners could not have been placed at all.
        held = group.foreach_env_runner(
            lambda r: ray.get_runtime_context().get_assigned_resources(), local_env_runner=False
        )
        assert [h.get("CPU") for h in held] == [1.0, 1.0], f"each runner should hold 1 CPU, got {held}"
        assert ray.available_resources().get("CPU", 0.0) == 0.0, f"driver holds CPU? {ray.available_resources()}"

        where = group.foreach_env_runner(lambda r: ray.get_runtime_context().get_node_id(), local_env_runner=False)
        assert sorted(where) == nodes, f"expected one runner on each node {nodes}, got {where}"

        for i in range(2):
            result = algo.train()
            assert _sampled(result) >= BATCH, f"iteration {i + 1}: sampled {_sampled(result)} < {BATCH} env steps"
            by_node = result["env_runners"].get(STEPS_KEY, {})
            assert sorted(by_node) == nodes and all(v > 0 for v in by_node.values()), (
                f"iteration {i + 1}: expected env steps from both nodes {nodes}, got {by_node}"
            )
            assert sum(by_node.values()) == _sampled(result), f"per-node {by_node} vs total {_sampled(result)}"
        assert result["fault_tolerance"]["num_healthy_workers"] == 2
        assert result["training_iteration"] == 2 and result["num_env_steps_sampled_lifetime"] >= 2 * BATCH


def test_training_survives_an_env_runner_killed_with_sigkill(local_ray: None) -> None:
    runners = {"num_env_runners": 2, "num_envs_per_env_runner": 2, "restart_failed": True, "restart_delay_s": 1.0}
    with _algorithm(runners, by="pid") as algo:
        group = algo.env_runner_group
        first = algo.train()
        assert _sampled(first) >= BATCH and group.num_healthy_remote_workers() == 2
        before = _runners(algo)
        assert sorted(before) == [1, 2], f"expected runners 1 and 2, got {before}"
        victim = 1
        victim_pid, victim_actor = before[victim]
        os.kill(victim_pid, signal.SIGKILL)
        t_kill = time.monotonic()
        while not _process_gone(victim_pid):
            assert time.monotonic() - t_kill < 10, f"runner process {victim_pid} still alive 10 s after SIGKILL"
            time.sleep(0.05)

        history = []  # (seconds since the kill, healthy runners after the iteration, env steps)
        while True:
            result = algo.train()  # must not raise: RLlib takes the dead runner out of service
            healthy = group.num_healthy_remote_workers()
            history.append((round(time.monotonic() - t_kill, 1), healthy, _sampled(result)))
            assert _sampled(result) >= BATCH, f"an iteration after the kill sampled too little: {history}"
            if healthy == 2:
                break
            assert time.monotonic() - t_kill < RESTORE_TIMEOUT_S, f"runner not back in {RESTORE_TIMEOUT_S} s: {history}"
        assert history[0][1] == 1, f"RLlib should have noticed the dead runner in the first iteration: {history}"

        after = _runners(algo)
        assert sorted(after) == [1, 2], f"expected runners 1 and 2 back in service, got {after}"
        new_pid, new_actor = after[victim]
        assert new_pid != victim_pid and new_actor == victim_actor, (
            f"expected the same actor {victim_actor} in a new process, got {after[victim]} (was pid {victim_pid})"
        )
        assert after[2] == before[2], "the runner that was not killed should be untouched"
        assert result["fault_tolerance"]["num_remote_worker_restarts"] == 1, result["fault_tolerance"]
        # RLlib restores a runner at the start of an iteration (weights and connector state synced from the
        # driver), so the restarted one already sampled in the iteration that brought it back.
        by_pid = result["env_runners"].get(STEPS_KEY, {})
        assert by_pid.get(str(new_pid), 0) > 0 and by_pid.get(str(before[2][0]), 0) > 0, (
            f"expected samples from pids {new_pid} (restarted) and {before[2][0]}, got {by_pid}"
        )
        print(f"\nafter SIGKILL: (s since kill, healthy runners, env steps) per iteration: {history}")


# ------------------------------------------------- encircle train --address on a cluster that loses parts

CLUSTER_RUN: dict[str, Any] = {
    "ppo": {"train_batch_size_per_learner": BATCH, "minibatch_size": 128, "num_epochs": 1},
    "env_runners": {
        "num_env_runners": 2,
        "num_envs_per_env_runner": 2,
        "num_cpus_per_env_runner": 1,
        "restart_failed": True,
        "restart_delay_s": 1.0,
    },
    "evaluation": {"interval": 0, "final_episodes": 4},
    "record": {"enabled": False},
    "curriculum": {"threshold": 1.0, "stages": [{"n_robots": 2}]},  # never passes: the run goes to its limit
    "checkpoint_interval": 2,
    "stop": {"iterations": 16, "env_steps": None, "minutes": None},
}
"""A run of 16 updates on 3 CPUs: the trial's driver (1) and two env runners (1 each)."""
FAST_NODE_DEATH = {"RAY_health_check_period_ms": "500", "RAY_health_check_failure_threshold": "4"}
"""The head's GCS declares a silent node dead after about 2 s (Ray's default is about 15 s)."""


def _actor_pids(class_name: str, ray_tmpdir: Path) -> list[int]:
    """Pids of the Ray worker processes running an actor of ``class_name`` (by their titles) in the Ray whose
    temp dir is ``ray_tmpdir`` (their environment says so: another test's Ray on this machine is not ours)."""
    pids = []
    mine = f"RAY_TMPDIR={ray_tmpdir}".encode()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError):
                title = (entry / "cmdline").read_bytes().split(b"\0")[0].decode(errors="replace")
                if title.startswith(f"ray::{class_name}") and mine in (entry / "environ").read_bytes().split(b"\0"):
                    pids.append(int(entry.name))
    return sorted(pids)


def _result_lines(run_dir: Path) -> list[dict[str, Any]]:
    import json

    files = list(run_dir.glob("*/trial_*/result.json"))
    if not files:
        return []
    lines = files[0].read_text().splitlines()
    return [json.loads(line) for line in lines if line.strip().endswith("}")]


def test_encircle_train_on_two_nodes_survives_a_killed_env_runner_and_a_lost_node(
    ray_tmpdir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """`encircle train --address` on a head (1 CPU) and a worker node (2 CPUs): one env runner SIGKILLed, later
    the worker node killed (its raylet and every process on it, no clean-up) and a new node added, as an
    autoscaler would. The run finishes by itself, each update in its result lines once."""
    import subprocess
    import sys

    import yaml
    from ray.cluster_utils import Cluster

    for key, value in FAST_NODE_DEATH.items():
        monkeypatch.setenv(key, value)
    config = tmp_path / "cluster.yaml"
    config.write_text(yaml.safe_dump(CLUSTER_RUN))
    run_dir = tmp_path / "run"
    cluster = Cluster()
    log = open(tmp_path / "train.log", "w")  # noqa: SIM115 (closed below)
    proc = None
    try:
        cluster.add_node(num_cpus=1, include_dashboard=False)
        worker = cluster.add_node(num_cpus=2)
        cluster.wait_for_nodes()
        argv = ["train", "--config", str(config), "--out", str(run_dir), "--address", cluster.address]
        proc = subprocess.Popen(
            [sys.executable, "-m", "rllib_encircle.cli", *argv], stdout=log, stderr=subprocess.STDOUT, text=True
        )

        def wait_for(what: str, done: Callable[[list[dict[str, Any]]], bool], timeout: float = 240) -> list[dict]:
            """The result lines once ``done`` holds for them (a read while Tune copies the file sees none)."""
            t0 = time.monotonic()
            while not (lines := _result_lines(run_dir)) or not done(lines):
                assert proc is not None and proc.poll() is None, (tmp_path / "train.log").read_text()[-3000:]
                assert time.monotonic() - t0 < timeout, f"no {what} in {timeout} s"
                time.sleep(0.2)
            return lines

        killed_after = len(wait_for("second update", lambda lines: len(lines) >= 2))
        runners = _actor_pids("TeamEnvRunner", ray_tmpdir)
        assert len(runners) == 2, f"expected two env runner processes, found {runners}"
        os.kill(runners[0], signal.SIGKILL)
        lines = wait_for("runner restart", lambda seen: seen[-1]["fault_tolerance"]["num_remote_worker_restarts"] >= 1)
        restart_line = lines[-1]
        assert restart_line["fault_tolerance"]["num_healthy_workers"] == 2, restart_line["fault_tolerance"]

        lost_after = len(lines)
        assert lost_after < CLUSTER_RUN["stop"]["iterations"] - 2, "the run ended before the node could be lost"
        cluster.remove_node(worker, allow_graceful=False)  # SIGKILL to the raylet and everything on the node
        cluster.add_node(num_cpus=2)
        rc = proc.wait(timeout=300)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
        log.close()
        cluster.shutdown()
    text = (tmp_path / "train.log").read_text()
    assert rc == 0, text[-4000:]
    lines = _result_lines(run_dir)
    iterations = [line["training_iteration"] for line in lines]
    assert iterations == list(range(1, 17)), f"updates lost or repeated: {iterations}"
    assert (run_dir / "train" / "phase.json").is_file() or list(run_dir.glob("*/phase.json")), "the run finished"
    steps = [line["env_runners"]["num_env_steps_sampled_lifetime"] for line in lines]
    assert steps == sorted(steps) and all(line["env_runners"]["num_env_steps_sampled"] >= BATCH for line in lines)
    restored = [line["training_iteration"] for line in lines if "restored" in line]
    print(
        f"\nrunner killed after update {killed_after}, back by update {restart_line['training_iteration']}; "
        f"node lost after update {lost_after}; trial restored from a checkpoint at updates {restored}"
    )
