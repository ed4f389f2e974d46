"""Latency of one robot's decision: its own sensing in, K rounds of messages, its action out, on one core.

The decision is what :class:`~rllib_encircle.onboard.robot.Robot` runs each step: ``sense``, then ``receive``
K times with the broadcasts its neighbours sent (recorded from a real team step of the module at n robots after
``steps`` greedy steps of the batched module, by the robot that hears the most neighbours), through ONNX
Runtime (the exported graphs, one thread) and through torch
(one thread), timed one decision at a time. Every figure is in microseconds; median and p99 over the decisions.

Usage:
    encircle bench robot --checkpoint rllib_encircle/pretrained/table1_best
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from rllib_encircle.onboard.onnx_export import OnnxPieces, export_onnx
from rllib_encircle.onboard.robot import Message, Robot, RobotPieces, TorchPieces
from rllib_encircle.onboard.robot_policy import RobotPolicy
from rllib_encircle.onboard.team import team_step
from rllib_encircle.policies.checkpoint_info import task_config
from rllib_encircle.policies.learned import load_policy
from rllib_encircle.sim.observe import own_sensing
from rllib_encircle.sim.world import EncircleWorld


@dataclass(frozen=True)
class RobotBenchParams:
    """What ``encircle bench robot`` measures."""

    checkpoint: str = "rllib_encircle/pretrained/table1_best"
    robots: int = 8
    obstacles: int = 2
    decisions: int = 2000
    warmup: int = 200
    steps: int = 15
    seed: int = 0


def _decide(robot: Robot, sensing: dict[str, np.ndarray], index: int, inboxes: list[list[Message]]) -> int:
    robot.sense(sensing["target"][index], sensing["robot"][index], sensing["obstacles"][index],
                sensing["obstacle_mask"][index])  # fmt: skip
    for inbox in inboxes:
        robot.receive(inbox)
    return robot.action


def _time(pieces: RobotPieces, sensing: dict[str, np.ndarray], index: int, inboxes: list[list[Message]],
          params: RobotBenchParams) -> dict[str, float]:  # fmt: skip
    robot = Robot(pieces, index)
    for _ in range(params.warmup):
        _decide(robot, sensing, index, inboxes)
    times = np.empty(params.decisions)
    for d in range(params.decisions):
        start = time.perf_counter_ns()
        _decide(robot, sensing, index, inboxes)
        times[d] = (time.perf_counter_ns() - start) / 1e3
    return {
        "median_us": float(np.median(times)),
        "p99_us": float(np.percentile(times, 99)),
        "mean_us": float(times.mean()),
    }


def run_robot_bench(params: RobotBenchParams) -> dict[str, Any]:
    """Time one robot's decision through ONNX Runtime and torch, both on one thread; returns the figures."""
    torch.set_num_threads(1)
    learned = load_policy(params.checkpoint)
    policy = RobotPolicy.from_module(learned.module)
    config = task_config(params.robots, params.obstacles, 0.0, checkpoint=params.checkpoint)
    world = EncircleWorld(config, num_worlds=1, seed=params.seed)
    obs = world.reset()
    for _ in range(params.steps):  # a team on its way to the circle: most robots hear most others
        active = world.state.robot_active
        actions = np.zeros(active.shape, np.int64)
        actions[active] = learned.compute_actions({k: v[active] for k, v in obs.items()})
        result = world.step(actions)
        if result.terminated[0] or result.truncated[0]:
            break
        obs = result.obs
    sensing = {k: v[0] for k, v in own_sensing(world.state, world.geometry, config).items()}
    recorded: list[dict[int, list[Message]]] = []
    team_step([Robot(TorchPieces(policy), i) for i in range(config.max_robots)], sensing, world.geometry.comm[0],
              world.state.robot_active[0], inboxes=recorded)  # fmt: skip
    index = int(np.argmax(world.geometry.comm[0].sum(axis=1)))
    inboxes = [round_inboxes[index] for round_inboxes in recorded]
    with tempfile.TemporaryDirectory() as folder:
        export_onnx(policy, folder)
        figures = {
            "onnxruntime": _time(OnnxPieces(folder, threads=1), sensing, index, inboxes, params),
            "torch": _time(TorchPieces(policy), sensing, index, inboxes, params),
        }
    return {
        "checkpoint": params.checkpoint,
        "robots": params.robots,
        "neighbours_heard": len(inboxes[0]),
        "obstacles_seen": int(sensing["obstacle_mask"][index].sum()),
        "rounds": policy.rounds,
        "decisions": params.decisions,
        "threads": 1,
        "figures": figures,
    }


def format_robot_bench(result: dict[str, Any]) -> str:
    """The figures as a small table."""
    lines = [
        f"one robot's decision: n = {result['robots']}, {result['neighbours_heard']} neighbours heard, "
        f"{result['obstacles_seen']} obstacles seen, K = {result['rounds']} rounds, {result['decisions']} "
        "decisions, 1 thread",
        f"{'runtime':<12} | {'median us':>10} | {'p99 us':>10} | {'mean us':>10}",
    ]
    for name, f in result["figures"].items():
        lines.append(f"{name:<12} | {f['median_us']:>10.1f} | {f['p99_us']:>10.1f} | {f['mean_us']:>10.1f}")
    return "\n".join(lines)
