"""The decentralised runtime: a team of per-robot policies, message by message, equals the batched module.

Episodes are recorded first (the batched module's greedy steps, as world states), then replayed: at every
step each robot runs :class:`~rllib_encircle.onboard.robot.Robot` on its own sensing and the broadcasts of the
robots that hear it, and the actions and logits are compared with the batched module's on the team views.
"""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.onboard.robot import Message, Robot, TorchPieces
from rllib_encircle.onboard.robot_policy import RobotPolicy
from rllib_encircle.onboard.team import team_step
from rllib_encircle.onboard.weights import load_robot_policy, save_robot_policy
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import LearnedPolicy, load_policy
from rllib_encircle.sim.disturbance import Disturbance, sensed_world
from rllib_encircle.sim.geometry import team_geometry
from rllib_encircle.sim.observe import observe, own_sensing
from rllib_encircle.sim.state import WorldState
from rllib_encircle.sim.world import EncircleWorld

PRETRAINED = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained"
MODULES = ("table1_paper", "table1_best", "nearby")
"""The paper's GAT and obstacle encoding; GATv2 with relative obstacles; and that with the nearby-robot LSTM (random
weights, ``nearby_module_dir``)."""
TEAM_SIZES = (2, 3, 4, 5, 6, 7, 8, 12)  # 12: beyond the training size
STEPS = 25


def record_episode(policy: LearnedPolicy, config, seed: int) -> list[WorldState]:
    """The states of one greedy episode of the batched policy (reset first), at most STEPS steps."""
    world = EncircleWorld(config, num_worlds=1, seed=seed)
    obs = world.reset()
    states = [world.state.copy()]
    for _ in range(STEPS):
        active = world.state.robot_active
        actions = np.zeros(active.shape, np.int64)
        actions[active] = policy.compute_actions(flatten_robots(obs, active))
        result = world.step(actions)
        states.append(world.state.copy())
        if result.terminated[0] or result.truncated[0]:
            break
        obs = result.obs
    return states


def batched_logits(policy: LearnedPolicy, obs: dict[str, np.ndarray], active: np.ndarray, double: bool) -> np.ndarray:
    rows = flatten_robots(obs, active)
    module = policy.module
    with torch.no_grad():
        batch = {k: torch.as_tensor(v, dtype=torch.float64 if double else torch.float32) for k, v in rows.items()}
        return module.forward_inference({"obs": batch})["action_dist_inputs"].numpy()


@pytest.fixture(scope="module", params=MODULES)
def module_pair(request: pytest.FixtureRequest) -> tuple[str, LearnedPolicy, LearnedPolicy]:
    path = request.getfixturevalue("nearby_module_dir") if request.param == "nearby" else PRETRAINED / request.param
    policy = load_policy(path)
    policy64 = LearnedPolicy(copy.deepcopy(policy.module).double())
    return str(path), policy, policy64


@pytest.mark.parametrize("n", TEAM_SIZES)
def test_decentralised_team_equals_the_batched_module(module_pair, n: int) -> None:
    path, policy, policy64 = module_pair
    config = task_config(n, 2, 0.4, checkpoint=path)
    pieces = TorchPieces(RobotPolicy.from_module(policy.module))
    pieces64 = TorchPieces(RobotPolicy.from_module(policy64.module))
    robots = [Robot(pieces, i) for i in range(config.max_robots)]
    robots64 = [Robot(pieces64, i) for i in range(config.max_robots)]
    states = record_episode(policy, config, seed=100 + n)
    assert len(states) > 5
    for state in states:
        geom = team_geometry(state, config)
        active = state.robot_active
        obs = observe(state, geom, config)
        sensing = {k: v[0] for k, v in own_sensing(state, geom, config).items()}
        mine = team_step(robots, sensing, geom.comm[0], active[0])[active[0]]  # (n, A), float32
        mine64 = team_step(robots64, sensing, geom.comm[0], active[0])[active[0]]
        theirs = batched_logits(policy, obs, active, double=False)
        theirs64 = batched_logits(policy64, obs, active, double=True)
        assert np.array_equal(mine.argmax(1), theirs.argmax(1)), "decentralised and batched actions differ"
        assert np.abs(mine - theirs64).max() < 1e-5  # float32 runtime vs the exact (float64) batched logits
        assert np.abs(mine64 - theirs64).max() < 1e-9  # the same computation: equal but for rounding


def test_lost_messages_equal_the_batched_module_on_the_surviving_graph(module_pair) -> None:
    """Under message loss (and noisy self-sensing), the team hears over the links that stay up; the batched
    module's team views over the same links give the same logits (what ``eval --message-loss`` measures)."""
    path, policy, policy64 = module_pair
    config = task_config(8, 2, 0.0, checkpoint=path).replace(message_loss=0.3)
    pieces64 = TorchPieces(RobotPolicy.from_module(policy64.module))
    robots = [Robot(pieces64, i) for i in range(8)]
    rng = np.random.default_rng(0)
    dropped = 0
    lossy_world = EncircleWorld(config, num_worlds=1, seed=0)
    for state in record_episode(policy, config, seed=5)[:10]:
        lossy_world.load_state(state)
        lossy = lossy_world.geometry  # this step's links that are up
        dropped += int((team_geometry(state, config).comm & ~lossy.comm).sum())
        sensed, sensed_geom = sensed_world(state, lossy, config, Disturbance(position_noise=0.01), rng)
        sensing = {k: v[0] for k, v in own_sensing(sensed, sensed_geom, config).items()}
        mine = team_step(robots, sensing, lossy.comm[0], state.robot_active[0])[state.robot_active[0]]
        theirs = batched_logits(policy64, observe(sensed, sensed_geom, config), state.robot_active, double=True)
        assert np.abs(mine - theirs).max() < 1e-9
    assert dropped > 0


def test_robot_refuses_calls_out_of_protocol() -> None:
    pieces = TorchPieces(RobotPolicy(EncircleModelConfig(), n_actions=4))
    robot = Robot(pieces, index=0, neighbour_slots=2)
    with pytest.raises(RuntimeError, match="receive before sense"):
        robot.receive([])
    with pytest.raises(RuntimeError, match="not decided"):
        _ = robot.action
    robot.sense(np.zeros(4), np.zeros(5), np.zeros((1, 4)), np.ones(1))
    stale = Message(sender=1, round=2, e=np.zeros(128, np.float32), key=np.zeros(1, np.float32), state=np.zeros(4))
    with pytest.raises(ValueError, match="round 1"):
        robot.receive([stale])
    crowd = [
        Message(j, 1, e=np.zeros(128, np.float32), key=np.zeros(1, np.float32), state=np.zeros(4)) for j in range(3)
    ]
    with pytest.raises(ValueError, match="2 neighbour slots"):
        robot.receive(crowd)


def test_robot_policy_file_round_trips_and_refuses_others(tmp_path: Path) -> None:
    policy = RobotPolicy.from_module(load_policy(PRETRAINED / "table2_best").module)
    path = tmp_path / "robot.safetensors"
    save_robot_policy(policy, path)
    loaded = load_robot_policy(path)
    assert loaded.config == policy.config and loaded.n_actions == policy.n_actions == 9
    for (name, a), (_, b) in zip(policy.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert torch.equal(a, b), name
    assert not any(k.startswith("critic.") for k in loaded.state_dict())
    garbage = tmp_path / "garbage.safetensors"
    garbage.write_bytes(b"not a safetensors file")
    with pytest.raises(ValueError, match="garbage.safetensors: not a readable safetensors file"):
        load_robot_policy(garbage)


def test_the_robot_runtime_loads_and_acts_without_ray(tmp_path: Path) -> None:
    path = tmp_path / "robot.safetensors"
    save_robot_policy(RobotPolicy.from_module(load_policy(PRETRAINED / "table1_best").module), path)
    script = (
        "import sys, numpy as np\n"
        "from rllib_encircle.onboard.robot import Robot, TorchPieces\n"
        "from rllib_encircle.onboard.weights import load_robot_policy\n"
        f"robot = Robot(TorchPieces(load_robot_policy({str(path)!r})), index=0)\n"
        "robot.sense(np.zeros(4), np.ones(5), np.zeros((2, 4)), np.ones(2))\n"
        "while robot.receive([]) is not None: pass\n"
        "print(robot.action, sorted(m for m in ('ray', 'gymnasium', 'pettingzoo') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout.split()
    assert int(out[0]) in range(4) and out[1:] == ["[]"]  # no Ray, no gymnasium: torch, numpy, safetensors
