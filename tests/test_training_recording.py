"""Episode recording during training: the config, the options, and a short real run with recording on.

The real runs build the algorithm with ``build_ppo_config`` (Ray on 2 CPUs, no remote env runners, a tiny
batch, the simulator's evaluation every iteration) and read the files back with the episode-log reader and validator.
"""

from __future__ import annotations

import argparse
import asyncio
import threading
from pathlib import Path

import pytest
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from rllib_encircle.episode_log.schema import TOPIC_SCENE
from rllib_encircle.training.config import TrainConfig
from rllib_encircle.training.ppo_config import build_ppo_config
from rllib_encircle.training.recording import EPISODE_SLOTS, RUN, EpisodeRecordingCallback, recording_due, stage_of
from tests.foxglove_client import free_port, receive

K = 2
ITERATIONS = 2
TINY = {
    "ppo": {"train_batch_size_per_learner": 200, "minibatch_size": 128, "num_epochs": 1},
    "env_runners": {"num_env_runners": 0, "num_envs_per_env_runner": 2},
    "evaluation": {"interval": 1, "episodes": 4, "final_episodes": 0},
    "stop": {"env_steps": None, "minutes": None, "iterations": ITERATIONS},
    "record": {"enabled": True, "episodes": K, "interval": 1},
    "checkpoint_interval": 0,
}


def _callback_classes(cfg: TrainConfig) -> list[type]:
    callbacks = build_ppo_config(cfg).callbacks_class
    return [getattr(c, "func", c) for c in callbacks]


# ------------------------------------------------------------------------------------------- config


@pytest.mark.parametrize(
    ("record", "named"),
    [
        ({"episodes": 0}, "record.episodes"),
        ({"episodes": EPISODE_SLOTS + 1}, "record.episodes"),
        ({"interval": 0}, "record.interval"),
        ({"enabled": "yes"}, "record.enabled"),
        ({"every": 2}, "every"),
    ],
)
def test_bad_record_config_names_the_field(record: dict, named: str) -> None:
    with pytest.raises(ValueError, match=named):
        TrainConfig.from_dict({"record": record})


def test_record_config_round_trips_and_registers_the_callback_only_when_on() -> None:
    on = TrainConfig.from_dict(TINY)
    assert TrainConfig.from_dict(on.to_dict()) == on
    assert EpisodeRecordingCallback in _callback_classes(on)
    off = TrainConfig.from_dict({**TINY, "record": {"enabled": False}})
    assert EpisodeRecordingCallback not in _callback_classes(off), "recording off must register no callback"
    no_eval = TrainConfig.from_dict({**TINY, "evaluation": {"interval": 0}})
    assert EpisodeRecordingCallback not in _callback_classes(no_eval), "no evaluation rounds: nothing to record"


def test_due_rounds_and_stage() -> None:
    assert [i for i in range(1, 7) if recording_due(i, 1, 1)] == [1, 2, 3, 4, 5, 6]
    assert [i for i in range(1, 13) if recording_due(i, 2, 3)] == [6, 12]
    assert not any(recording_due(i, 0, 1) for i in range(1, 10))
    assert stage_of({}) == 0 and stage_of({"curriculum/stage": 3}) == 3 and stage_of({"curriculum": {"stage": 2}}) == 2


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The config of the one train phase the options describe."""
    from rllib_encircle.cli.train import recipe_from_args

    (phase,) = recipe_from_args(args).phases
    return phase.config


def test_record_options() -> None:
    from rllib_encircle.cli.train import add_train_arguments

    parser = add_train_arguments(argparse.ArgumentParser())
    assert config_from_args(parser.parse_args(["--out", "x"])).record == TrainConfig().record
    assert not config_from_args(parser.parse_args(["--out", "x", "--no-record-episodes"])).record.enabled
    assert config_from_args(parser.parse_args(["--out", "x", "--record-episodes", "5"])).record.episodes == 5
    for bad in (["--record-episodes", "0"], ["--record-episodes", "3", "--no-record-episodes"]):
        with pytest.raises(SystemExit):
            parser.parse_args(["--out", "x", *bad])


# ------------------------------------------------------------------------------------- real training


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Train ITERATIONS tiny iterations with recording on; stop Ray. (A run with recording off writes no
    episodes/ folder: tests/test_curriculum.py's Tune runs, whose config has it off, check that.)"""
    ray = pytest.importorskip("ray")

    out = {"on": tmp_path_factory.mktemp("record_on")}
    port = free_port()
    configs = {"on": TrainConfig.from_dict({**TINY, "record": {**TINY["record"], "live_port": port}})}
    viewer: dict[str, object] = {}  # a real Foxglove WebSocket client, waiting for the live view to come up

    def watch() -> None:
        viewer["got"] = asyncio.run(receive(port, (TOPIC_SCENE,), until_idle=20.0, at_most=3, connect_for=300.0))[1]

    client = threading.Thread(target=watch, daemon=True)
    client.start()
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        for name, cfg in configs.items():
            algo = build_ppo_config(cfg, trial_dir=out[name]).build_algo()
            try:
                for _ in range(ITERATIONS):
                    algo.train()
            finally:
                algo.stop()
    finally:
        ray.shutdown()
    client.join(timeout=120)
    out["live"] = viewer.get("got")  # type: ignore[assignment]
    return out


def test_training_writes_the_expected_episode_files(runs: dict[str, Path]) -> None:
    from rllib_encircle.episode_log import read_episode
    from rllib_encircle.episode_log.check import check_file

    folder = runs["on"] / "episodes"
    files = sorted(p.name for p in folder.iterdir())
    expected = [f"{RUN}_s000_e{i * EPISODE_SLOTS + k:08d}.mcap" for i in range(1, ITERATIONS + 1) for k in range(K)]
    assert files == expected, f"expected rounds x K = {ITERATIONS} x {K} files {expected}, got {files}"
    for path in folder.iterdir():
        report = check_file(path)
        assert report.status == "ok", f"{path.name}: expected ok, got {report.status}: {report.problems}"
    episode = read_episode(folder / expected[-1])
    cfg = TrainConfig.from_dict(TINY)
    assert episode.meta.policy_kind == "training", f"expected policy kind training, got {episode.meta.policy_kind}"
    assert (episode.meta.run, episode.meta.stage, episode.meta.episode) == (RUN, 0, ITERATIONS * EPISODE_SLOTS + 1)
    assert episode.config == cfg.env, f"expected the training task {cfg.env}, got {episode.config}"
    assert episode.meta.seed == cfg.seed * 100_003 + ITERATIONS, "files carry the evaluation round's seed"


def test_training_serves_its_recorded_episodes_live(runs: dict) -> None:
    """record.live_port: the recorded evaluation episodes also reach a Foxglove WebSocket client as they are written."""
    got = runs["live"]
    assert got is not None and len(got[TOPIC_SCENE]) == 3, "the viewer got no /scene messages from the training"
    scene = SceneUpdate()
    scene.ParseFromString(got[TOPIC_SCENE][-1])
    assert sum(e.id.startswith("robot") for e in scene.entities) == TrainConfig.from_dict(TINY).env.n_robots


def test_no_part_files(runs: dict[str, Path]) -> None:
    assert not list(runs["on"].rglob("*.part")), "every recording must be complete"


def test_bad_live_port_is_refused() -> None:
    with pytest.raises(ValueError, match="record.live_port"):
        TrainConfig.from_dict({"record": {"live_port": 70000}})
