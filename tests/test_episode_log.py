"""Episode MCAP files: written from the real simulator, read back with the mcap reader, compared step by step."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgba
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from rllib_encircle import render
from rllib_encircle.episode_log import PART_SUFFIX, EpisodeMeta, EpisodeRecorder, Outcome, read_episode
from rllib_encircle.episode_log import scene as scene_module
from rllib_encircle.episode_log.check import check_file
from rllib_encircle.episode_log.metadata import config_from_metadata, config_to_metadata, run_name
from rllib_encircle.episode_log.metrics import NO_ACTION
from rllib_encircle.episode_log.schema import (
    ROBOT_FIELDS,
    TEAM_FIELDS,
    TOPIC_EPISODE,
    TOPIC_METRICS,
    TOPIC_SCENE,
    TOPIC_SCHEMAS,
)
from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.policies import make_policy
from rllib_encircle.rollout import episode_seed, rollout_episodes
from rllib_encircle.sim import EncircleWorld, EnvConfig, StepResult, WorldState
from rllib_encircle.sim.geometry import team_geometry

ROOT = Path(__file__).resolve().parents[1]
LAYOUT = ROOT / "foxglove" / "encircle_layout.json"
# A moving target, obstacles, padding slots left empty (n < N_max) and a random policy (collisions).
CONFIG = EnvConfig(n_robots=6, n_obstacles=3, target_speed=0.4, max_steps=25)


@dataclass
class Recorded:
    """An episode written from the simulator, with everything the simulator said along the way."""

    path: Path
    config: EnvConfig
    meta: EpisodeMeta
    states: list[WorldState]  # T + 1 states (B worlds), reset first
    results: list[StepResult]  # T
    actions: list[np.ndarray]  # T of (B, N)
    world_index: int


def record(
    folder: Path,
    config: EnvConfig = CONFIG,
    *,
    num_worlds: int = 1,
    world_index: int = 0,
    policy: str = "random",
    seed: int = 3,
) -> Recorded:
    """Run ``policy`` on B worlds and record world ``world_index`` until its episode ends."""
    world = EncircleWorld(config, num_worlds=num_worlds, seed=seed)
    agent = make_policy(policy, config, seed=seed)
    obs = world.reset()
    meta = EpisodeMeta(
        run="test", episode=world_index, seed=seed, policy=policy, policy_kind=policy, world_index=world_index
    )
    path = folder / meta.file_name
    states, results, actions = [world.state.copy()], [], []
    with EpisodeRecorder(path, config, meta) as recorder:
        recorder.record_reset(world.state)
        while not recorder.done:
            rows = world.state.robot_active
            act = np.zeros(rows.shape, np.int64)
            act[rows] = agent.compute_actions(flatten_robots(obs, rows))
            result = world.step(act)
            recorder.record_step(world.state, result, act)
            obs = result.obs
            states.append(world.state.copy())
            results.append(result)
            actions.append(act)
    return Recorded(path, config, meta, states, results, actions, world_index)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    return record(tmp_path_factory.mktemp("episode"))


def decode_all(path: Path) -> dict[str, list[tuple[int, object]]]:
    """Every message of ``path`` decoded with the mcap reader and the file's own schemas, by topic."""
    out: dict[str, list[tuple[int, object]]] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for schema, channel, message, value in reader.iter_decoded_messages(log_time_order=False):
            assert schema is not None and schema.name == TOPIC_SCHEMAS[channel.topic]
            out.setdefault(channel.topic, []).append((message.log_time, value))
    return out


def entities(scene: object) -> dict[str, object]:
    return {entity.id: entity for entity in scene.entities}  # type: ignore[attr-defined]


def xy(position: object) -> tuple[float, float]:
    return (position.x, position.y)  # type: ignore[attr-defined]


def test_every_message_decodes_with_the_files_schemas(recorded: Recorded) -> None:
    messages = decode_all(recorded.path)
    steps = len(recorded.results)
    assert steps >= 1
    assert {topic: len(values) for topic, values in messages.items()} == {
        TOPIC_SCENE: steps + 1,
        TOPIC_METRICS: steps + 1,
        TOPIC_EPISODE: 2,
    }
    for topic in (TOPIC_SCENE, TOPIC_METRICS):
        times = [t for t, _ in messages[topic]]
        assert times == [t * 100_000_000 for t in range(steps + 1)], f"{topic}: log times must be step * dt"


def test_scene_positions_radii_and_edges_equal_the_simulators(recorded: Recorded) -> None:
    config, b = recorded.config, recorded.world_index
    scenes = [value for _, value in decode_all(recorded.path)[TOPIC_SCENE]]
    assert len(scenes) == len(recorded.states)
    for t, (scene, state) in enumerate(zip(scenes, recorded.states, strict=True)):
        world = state.select(b)
        found = entities(scene)
        robots = np.flatnonzero(world.robot_active[0])
        obstacles = np.flatnonzero(world.obstacle_active[0])
        expected_ids = {f"robot_{i}" for i in robots} | {f"obstacle_{k}" for k in obstacles}
        expected_ids |= {"target", "comm_edges", "rho_circle", "arena"}
        assert set(found) == expected_ids, f"step {t}: entity ids"
        for entity in scene.entities:
            assert entity.frame_id == "world"
            assert entity.timestamp.seconds * 10**9 + entity.timestamp.nanos == t * 100_000_000

        discs = [(f"robot_{i}", world.robot_pos[0, i], config.robot_radius) for i in robots]
        discs += [("target", world.target_pos[0], config.target_radius)]
        discs += [(f"obstacle_{k}", world.obstacle_pos[0, k], config.obstacle_radius) for k in obstacles]
        for entity_id, centre, radius in discs:
            (cylinder,) = found[entity_id].cylinders
            assert xy(cylinder.pose.position) == (centre[0], centre[1]), f"step {t}: {entity_id} position"
            assert (cylinder.size.x, cylinder.size.y) == (2 * radius, 2 * radius), f"step {t}: {entity_id} radius"

        # Velocity arrows: length / ARROW_SECONDS is the speed, the yaw its direction.
        for entity_id, velocity in [(f"robot_{i}", world.robot_vel[0, i]) for i in robots] + [
            ("target", world.target_vel[0])
        ]:
            arrows = found[entity_id].arrows
            if not velocity.any():
                assert len(arrows) == 0
                continue
            (arrow,) = arrows
            speed = (arrow.shaft_length + arrow.head_length) / scene_module.ARROW_SECONDS
            yaw = 2 * math.atan2(arrow.pose.orientation.z, arrow.pose.orientation.w)
            np.testing.assert_allclose([speed * math.cos(yaw), speed * math.sin(yaw)], velocity, atol=1e-12)

        # Communication edges: exactly the simulator's pairs, as segments between robot centres.
        comm = team_geometry(world, config).comm[0]
        slot_of = {(world.robot_pos[0, i, 0], world.robot_pos[0, i, 1]): int(i) for i in robots}
        points = [xy(p) for p in found["comm_edges"].lines[0].points]
        pairs = {tuple(sorted((slot_of[a], slot_of[c]))) for a, c in zip(points[::2], points[1::2], strict=True)}
        expected = {(int(i), int(j)) for i, j in zip(*np.nonzero(np.triu(comm, k=1)), strict=True)}
        assert len(points) == 2 * len(expected) and pairs == expected, f"step {t}: communication edges"

        (rho,) = found["rho_circle"].lines
        assert xy(rho.pose.position) == (world.target_pos[0, 0], world.target_pos[0, 1])
        radii = [math.hypot(p.x, p.y) for p in rho.points]
        np.testing.assert_allclose(radii, config.encircle_radius, rtol=1e-12)


def test_metrics_equal_the_simulators_at_every_step(recorded: Recorded) -> None:
    config, b = recorded.config, recorded.world_index
    metrics = [value for _, value in decode_all(recorded.path)[TOPIC_METRICS]]
    for t, (m, state) in enumerate(zip(metrics, recorded.states, strict=True)):
        world = state.select(b)
        geom = team_geometry(world, config)
        robots = np.flatnonzero(world.robot_active[0])
        assert m.step == t
        assert [r.index for r in m.robots] == list(robots)
        assert m.largest_bearing_gap == np.max(geom.gap[0])
        assert (m.target_x, m.target_y, m.target_vx, m.target_vy) == (*world.target_pos[0], *world.target_vel[0])
        gap_of = {int(geom.order[0, k]): geom.gap[0, k] for k in range(len(robots))}
        for r in m.robots:
            i = r.index
            assert r.distance_error == geom.target_dist[0, i] - config.encircle_radius
            assert r.bearing_gap == gap_of[i]
            assert (r.x, r.y, r.vx, r.vy) == (*world.robot_pos[0, i], *world.robot_vel[0, i])
        if t == 0:
            assert all(r.action == NO_ACTION and math.isnan(r.reward) for r in m.robots)
            assert math.isnan(m.team_reward)
            continue
        result, actions = recorded.results[t - 1], recorded.actions[t - 1]
        assert m.encircled == bool(result.encircled[b])
        assert m.collisions == int(result.collided[b].sum())
        assert m.team_reward == pytest.approx(float(result.reward[b, robots].mean()), abs=1e-15)
        for r in m.robots:
            i = r.index
            assert r.action == actions[b, i]
            assert r.reward == result.reward[b, i]
            assert r.reward_collision == result.terms.collision[b, i]
            assert r.reward_radius == result.terms.radius[b]
            assert r.reward_spacing == result.terms.spacing[b]
            assert r.nearest_gap == result.terms.min_gap[b, i]
            assert r.collided == bool(result.collided[b, i])


def test_metadata_round_trips(recorded: Recorded) -> None:
    episode = read_episode(recorded.path)
    assert episode.meta == recorded.meta
    assert episode.config == recorded.config
    b = recorded.world_index
    rewards = [float(r.reward[b, r.terms.active[b]].mean()) for r in recorded.results]
    colliding = [int(r.collided[b].sum()) for r in recorded.results]
    last = recorded.results[-1]
    expected = Outcome(
        ended_by="encircled" if last.terminated[b] else "time_limit",
        success=bool(last.encircled[b]),
        length=len(recorded.results),
        collided=any(colliding),
        collision_steps=sum(c > 0 for c in colliding),
        robot_collisions=sum(colliding),
        mean_per_step_reward=sum(rewards) / len(rewards),
    )
    assert episode.outcome is not None
    assert episode.outcome.mean_per_step_reward == pytest.approx(expected.mean_per_step_reward, rel=1e-12)
    assert dataclasses.replace(episode.outcome, mean_per_step_reward=0.0) == dataclasses.replace(
        expected, mean_per_step_reward=0.0
    )
    # The /episode messages mirror the metadata records for Foxglove's Raw Messages panel.
    first, final = episode.infos
    as_dict = lambda pairs: {p.key: p.value for p in pairs}  # noqa: E731
    assert as_dict(first.config) == episode.metadata["config"] == as_dict(final.config)
    assert as_dict(first.episode) == episode.metadata["episode"]
    assert len(first.outcome) == 0 and as_dict(final.outcome) == episode.metadata["outcome"]


def test_states_rebuilt_from_the_file_equal_the_simulators(recorded: Recorded) -> None:
    rebuilt = read_episode(recorded.path).states()
    assert len(rebuilt) == len(recorded.states)
    for t, (mine, theirs) in enumerate(zip(rebuilt, recorded.states, strict=True)):
        theirs = theirs.select(recorded.world_index)
        for name in ("robot_pos", "robot_vel", "robot_active", "target_pos", "target_vel", "obstacle_pos"):
            np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name), err_msg=f"step {t}: {name}")
        np.testing.assert_array_equal(mine.obstacle_active, theirs.obstacle_active)
        assert mine.steps[0] == theirs.steps[0] == t


def test_recording_without_step_results_writes_the_same_bytes(recorded: Recorded, tmp_path: Path) -> None:
    """A callback that kept no StepResult passes None; the numbers recomputed from the state are the same."""
    again = tmp_path / recorded.path.name
    with EpisodeRecorder(again, recorded.config, recorded.meta) as recorder:
        recorder.record_reset(recorded.states[0])
        for state, actions in zip(recorded.states[1:], recorded.actions, strict=True):
            recorder.record_step(state, None, actions[recorded.world_index])
    assert again.read_bytes() == recorded.path.read_bytes()


def test_config_metadata_is_exact_for_every_field() -> None:
    config = EnvConfig(
        n_robots=7, n_obstacles=1, target_speed=0.6, frame="target", noop_action=True, dt=0.05, comm_range=0.7
    )
    record = config_to_metadata(config)
    assert set(record) == set(config.to_dict()) and all(isinstance(v, str) for v in record.values())
    assert config_from_metadata(record) == config
    with pytest.raises(ValueError, match="unknown EnvConfig fields"):
        config_from_metadata({**record, "speed_of_light": "1"})


def test_recording_world_b_of_a_batch_records_that_world(tmp_path: Path) -> None:
    rec = record(tmp_path, EnvConfig(n_robots=3, n_obstacles=1, max_steps=6), num_worlds=3, world_index=2)
    rebuilt = read_episode(rec.path).states()
    for mine, theirs in zip(rebuilt, rec.states, strict=True):
        np.testing.assert_array_equal(mine.robot_pos, theirs.select(2).robot_pos)
    assert not np.array_equal(rec.states[0].robot_pos[0], rec.states[0].robot_pos[2])


def test_same_seed_writes_the_same_bytes(tmp_path: Path) -> None:
    config = EnvConfig(n_robots=4, n_obstacles=2, max_steps=10)
    first = rollout_episodes(make_policy("random", config, seed=5), config, tmp_path / "a", 2, seed=5)
    second = rollout_episodes(make_policy("random", config, seed=5), config, tmp_path / "b", 2, seed=5)
    for a, b in zip(first, second, strict=True):
        assert a.path.name == b.path.name
        assert a.path.read_bytes() == b.path.read_bytes(), "no wall clock or randomness may reach the file"
    episode = read_episode(first[1].path)
    assert episode.meta.episode_seed == episode_seed(5, 1)
    # The episode seed alone reproduces the episode's first state.
    world = EncircleWorld(config, num_worlds=1, seed=episode.meta.episode_seed)
    world.reset()
    np.testing.assert_array_equal(episode.states()[0].robot_pos, world.state.robot_pos)


def test_an_interrupted_episode_is_finished_as_a_readable_part_file(tmp_path: Path) -> None:
    config = EnvConfig(n_robots=3, n_obstacles=1)
    world = EncircleWorld(config, num_worlds=1, seed=0)
    world.reset()
    path = tmp_path / "x_s000_e00000000.mcap"
    with pytest.raises(KeyboardInterrupt), EpisodeRecorder(path, config) as recorder:
        recorder.record_reset(world.state)
        for _ in range(4):
            actions = np.zeros((1, config.max_robots), np.int64)
            result = world.step(actions)
            recorder.record_step(world.state, result, actions)
        raise KeyboardInterrupt
    part = tmp_path / ("x_s000_e00000000.mcap" + PART_SUFFIX)
    assert not path.exists(), "an interrupted episode must not get the finished name"
    assert part.exists()
    report = check_file(part)
    assert report.status == "incomplete", report.problems
    assert any("ended_by=interrupted after 4 steps" in reason for reason in report.incomplete)
    episode = read_episode(part)
    assert episode.outcome is not None and episode.outcome.ended_by == "interrupted" and not episode.outcome.complete
    assert len(episode.scenes) == 5


def test_closing_early_keeps_the_part_name(tmp_path: Path) -> None:
    config = EnvConfig(n_robots=2, n_obstacles=0)
    world = EncircleWorld(config, num_worlds=1, seed=0)
    world.reset()
    recorder = EpisodeRecorder(tmp_path / "early.mcap", config)
    recorder.record_reset(world.state)
    outcome = recorder.close()
    assert outcome.ended_by == "closed_early" and outcome.length == 0 and math.isnan(outcome.mean_per_step_reward)
    assert not (tmp_path / "early.mcap").exists() and check_file(tmp_path / "early.mcap.part").status == "incomplete"
    assert recorder.close() is outcome


def test_recorder_misuse_is_refused(tmp_path: Path) -> None:
    config = EnvConfig(n_robots=2, n_obstacles=0, max_steps=2)
    with pytest.raises(ValueError, match="must end in '.mcap'"):
        EpisodeRecorder(tmp_path / "a.txt", config)
    with pytest.raises(ValueError, match="compression='brotli'"):
        EpisodeRecorder(tmp_path / "a.mcap", config, compression="brotli")
    world = EncircleWorld(config, num_worlds=1, seed=0)
    world.reset()
    actions = np.zeros((1, config.max_robots), np.int64)
    with EpisodeRecorder(tmp_path / "b.mcap", config) as recorder:
        with pytest.raises(RuntimeError, match="record_reset must be called"):
            recorder.record_step(world.state, world.step(actions), actions)
        world.reset()
        recorder.record_reset(world.state)
        with pytest.raises(RuntimeError, match="already called"):
            recorder.record_reset(world.state)
        world.step(actions)
        result = world.step(actions)  # two steps: the recorder missed one
        with pytest.raises(ValueError, match="at step 2, expected 1"):
            recorder.record_step(world.state, result, actions)


@pytest.mark.parametrize(
    ("changes", "words"),
    [
        ({"run": "a_b"}, "run='a_b'"),
        ({"stage": 1000}, "stage=1000 is out of range [0, 999]"),
        ({"episode": -1}, "episode=-1 is out of range"),
        ({"policy_kind": "oracle"}, "policy_kind='oracle'"),
        ({"seed": 1.5}, "seed must be an integer"),
    ],
)
def test_episode_meta_names_the_bad_field(changes: dict[str, object], words: str) -> None:
    with pytest.raises(ValueError, match=re.escape(words)):
        EpisodeMeta(**changes)  # type: ignore[arg-type]


def test_file_names_sort_by_run_stage_episode() -> None:
    keys = [
        (run, stage, episode) for run in ("ppo", "ppo-b", "a") for stage in (0, 2, 10) for episode in (1, 9, 10, 100)
    ]
    names = {EpisodeMeta(run=r, stage=s, episode=e).file_name: (r, s, e) for r, s, e in keys}
    in_listing = [names[name] for name in sorted(names)]
    for run in ("ppo", "ppo-b", "a"):
        mine = [key for key in in_listing if key[0] == run]
        assert mine == sorted(mine), "within a run, a listing must sort by stage, then episode"
        first = in_listing.index(mine[0])
        assert in_listing[first : first + len(mine)] == mine, "a run's files must be contiguous"
    assert run_name("ppo_n8 v0.4") == "ppo-n8-v0-4"


def test_scene_colours_are_the_renderers() -> None:
    for name in ("ROBOT_COLOUR", "TARGET_COLOUR", "OBSTACLE_COLOUR", "EDGE_COLOUR", "RHO_COLOUR"):
        assert getattr(scene_module, name) == getattr(render, name), name
        colour = scene_module.rgba(getattr(scene_module, name))
        np.testing.assert_allclose((colour.r, colour.g, colour.b, colour.a), to_rgba(getattr(render, name)))


def test_metadata_env_id_is_the_envs() -> None:
    from rllib_encircle.envs import ENV_ID
    from rllib_encircle.episode_log.metadata import ENV_ID as LOGGED

    assert LOGGED == ENV_ID


def test_layout_points_at_the_files_topics_and_fields() -> None:
    layout = json.loads(LAYOUT.read_text())
    assert set(layout) >= {"configById", "globalVariables", "userNodes", "playbackConfig", "layout"}
    panels = layout["configById"]

    def leaves(node: object) -> list[str]:
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])  # type: ignore[index]

    assert sorted(leaves(layout["layout"])) == sorted(panels), "every panel is placed once and configured"
    scene = next(c for pid, c in panels.items() if pid.startswith("3D!"))
    assert scene["cameraState"]["perspective"] is False and scene["cameraState"]["phi"] == 0, "top-down"
    assert scene["followTf"] == "world" and scene["topics"][TOPIC_SCENE]["visible"] is True
    raw = next(c for pid, c in panels.items() if pid.startswith("RawMessages!"))
    assert raw["topicPath"] == TOPIC_EPISODE
    robot_fields = {name for name, _ in ROBOT_FIELDS}
    team_fields = {name for name, _ in TEAM_FIELDS}
    plotted = [p["value"] for pid, c in panels.items() if pid.startswith("Plot!") for p in c["paths"]]
    assert any("distance_error" in p for p in plotted) and any(p.endswith(".reward") for p in plotted)
    for path in plotted:
        match = re.fullmatch(r"/metrics\.(?:robots\[(\d+)\]\.(\w+)|(\w+))", path)
        assert match is not None, f"unexpected plot path {path!r}"
        assert (match[2] in robot_fields) if match[2] else (match[3] in team_fields), path
