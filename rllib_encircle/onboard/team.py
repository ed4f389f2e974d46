"""A team of :class:`~rllib_encircle.onboard.robot.Robot`s stepped message by message over a communication graph.

This is how the decentralised policy runs on robots, simulated: every robot senses, then in each of K rounds
hands its broadcast to the robots that hear it, then decides. ``heard`` may drop links (message loss); the
batched module computes the same actions from team views built over the same graph
(``tests/test_onboard.py``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rllib_encircle.onboard.robot import Message, Robot, RobotPieces
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import own_sensing
from rllib_encircle.sim.world import EncircleWorld


def team_step(
    robots: Sequence[Robot],
    sensing: dict[str, np.ndarray],
    heard: np.ndarray,
    active: np.ndarray,
    inboxes: list[dict[int, list[Message]]] | None = None,
) -> np.ndarray:
    """One step of a team: each active robot senses, K rounds of messages over ``heard``, each decides.

    Args:
        robots: one Robot per slot (N).
        sensing: one world's own sensing (``sim.observe.own_sensing`` of world b): target (N, 4), robot (N, 5),
            obstacles (N, M, 4), obstacle_mask (N, M).
        heard: (N, N) bool, [i, j] True when robot i receives robot j's broadcasts this step (no self edges).
        active: (N,) bool robots in the team.
        inboxes: if given, each round's messages per robot are appended to it (K dicts), for replays.

    Returns:
        (N, n_actions) logits in the policy's float type; rows of inactive robots are zero.
    """
    team = [int(i) for i in np.flatnonzero(active)]
    outbox: dict[int, Message | None] = {
        i: robots[i].sense(
            sensing["target"][i], sensing["robot"][i], sensing["obstacles"][i], sensing["obstacle_mask"][i]
        )
        for i in team
    }
    for _ in range(robots[team[0]].pieces.rounds):
        inbox = {i: [m for j in team if j != i and heard[i, j] and (m := outbox[j]) is not None] for i in team}
        if inboxes is not None:
            inboxes.append(inbox)
        outbox = {i: robots[i].receive(inbox[i]) for i in team}
    decided = {i: robots[i].logits for i in team}
    logits = np.zeros((len(robots), robots[team[0]].pieces.n_actions), decided[team[0]].dtype)  # type: ignore[union-attr]
    for i in team:
        logits[i] = decided[i]
    return logits


def sample_team_steps(
    config: EnvConfig, steps: int, seed: int
) -> list[tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]]:
    """(sensing, heard, active) of ``steps`` team steps of one world on ``config``'s task, the robots pushed by
    random actions from a fresh layout: inputs to compare two runtimes on (no policy needed)."""
    world = EncircleWorld(config, num_worlds=1, seed=seed)
    world.reset()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        sensing = {k: v[0] for k, v in own_sensing(world.state, world.geometry, config).items()}
        out.append((sensing, world.geometry.comm[0].copy(), world.state.robot_active[0].copy()))
        result = world.step(rng.integers(0, config.n_actions, size=(1, config.max_robots)))
        if result.terminated[0] or result.truncated[0]:
            world.reset()
    return out


def largest_difference(a: RobotPieces, b: RobotPieces, steps: int = 10, robots: int = 8, seed: int = 0) -> float:
    """The largest logit difference between two runtimes of one policy (torch and ONNX Runtime, say) over
    ``steps`` random team steps of ``robots`` robots with 2 obstacles."""
    config = EnvConfig(n_robots=robots, max_robots=max(robots, 8), n_obstacles=2)
    worst = 0.0
    for sensing, heard, active in sample_team_steps(config, steps, seed):
        one = team_step([Robot(a, i) for i in range(config.max_robots)], sensing, heard, active)
        two = team_step([Robot(b, i) for i in range(config.max_robots)], sensing, heard, active)
        worst = max(worst, float(np.abs(one - two).max()))
    return worst
