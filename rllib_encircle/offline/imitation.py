"""Imitation of the scripted controller: a warm start for PPO, with DAgger rounds against drift.

The scripted controller (:class:`~rllib_encircle.policies.scripted.ScriptedPolicy`) is decentralised: it
reads only robot i's own observation, the very input the shared module gets. So its actions can be
cloned into an :class:`~rllib_encircle.models.encircle_module.EncircleRLModule` by supervised learning:

1. round 0 runs the scripted controller on the batched simulator and records every robot's observation
   and action, over the given team sizes;
2. each later round (DAgger) runs the module being trained, greedily, and labels the states *it* visits
   with the scripted actions, so the module learns to recover from its own mistakes;
3. after each round the module fits all data gathered so far: cross-entropy on the actions, and its
   value head regresses the discounted return of the executed episodes (PPO's gamma and reward scale),
   so that PPO continuing from it starts with a critic that fits the policy.

The result is a module dir, what ``encircle train --restore`` and ``encircle eval --checkpoint`` read.
Torch and numpy only: no Ray.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (torch's own convention)

from rllib_encircle.envs.common import action_space
from rllib_encircle.evaluation import flatten_robots
from rllib_encircle.offline.module_dir import build_module, write_module_dir
from rllib_encircle.offline.params import ImitationParams
from rllib_encircle.offline.widen import widen_actions
from rllib_encircle.policies.learned import LearnedPolicy, load_policy
from rllib_encircle.policies.scripted import ScriptedParams, ScriptedPolicy, avoidance_rows, soft_targets
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import OBS_KEYS
from rllib_encircle.sim.world import EncircleWorld


@dataclass
class Demonstrations:
    """Robot observations with the scripted action and the discounted return, one row each (R rows).

    Attributes:
        obs: per observation key, (R, ...) float32 (the shapes of ``sim.observe``, per robot).
        actions: (R,) int64 scripted actions.
        returns: (R,) float32 discounted, scaled return of the executed episode from that step on.
        avoid: (R,) bool, the obstacles change the controller's action there (all False unless asked).
        costs: (R, A) float32, the controller's best plan cost for each first action (``actions`` is
            each row's argmin).
    """

    obs: dict[str, np.ndarray]
    actions: np.ndarray
    returns: np.ndarray
    avoid: np.ndarray
    costs: np.ndarray

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    @staticmethod
    def concatenate(parts: Sequence[Demonstrations]) -> Demonstrations:
        """All rows of ``parts``, in order."""
        return Demonstrations(
            obs={k: np.concatenate([p.obs[k] for p in parts]) for k in OBS_KEYS},
            actions=np.concatenate([p.actions for p in parts]),
            returns=np.concatenate([p.returns for p in parts]),
            avoid=np.concatenate([p.avoid for p in parts]),
            costs=np.concatenate([p.costs for p in parts]),
        )


def discounted_returns(rewards: np.ndarray, alive: np.ndarray, gamma: float) -> np.ndarray:
    """Return G_t = sum_k gamma^k r_{t+k} of each robot within its episode (no bootstrap at the end).

    Args:
        rewards: (T, B, N) rewards of T steps.
        alive: (T, B, N) bool, the robot acted at that step (its episode was running).
        gamma: discount.

    Returns:
        (T, B, N) float64 returns; 0 where not alive.

    Example:
        >>> r = np.ones((3, 1, 1)); alive = np.ones((3, 1, 1), bool)
        >>> discounted_returns(r, alive, 0.5)[:, 0, 0].tolist()
        [1.75, 1.5, 1.0]
    """
    out = np.zeros(rewards.shape)
    running = np.zeros(rewards.shape[1:])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = np.where(alive[t], rewards[t] + gamma * running, 0.0)
        out[t] = running
    return out


def collect(
    actor: Callable[[dict[str, np.ndarray]], np.ndarray] | None,
    config: EnvConfig,
    episodes: int,
    seed: int,
    gamma: float,
    reward_scale: float,
    find_avoidance: bool = False,
    teacher: ScriptedParams | None = None,
) -> tuple[Demonstrations, float]:
    """Run ``episodes`` episodes at once, acting with ``actor`` (the scripted controller when None),
    and label every robot observation with the scripted controller's action (its settings ``teacher``;
    None: the defaults); with ``find_avoidance`` also mark the observations where that action differs
    from the controller's with the obstacles hidden.

    Returns:
        The labelled rows and the episodes' success rate under ``actor``.
    """
    expert = ScriptedPolicy(config, teacher)
    world = EncircleWorld(config, num_worlds=episodes, seed=seed)
    obs = world.reset()
    running = np.ones(episodes, bool)
    success = np.zeros(episodes, bool)
    steps_obs: list[dict[str, np.ndarray]] = []
    steps_labels, steps_costs, steps_avoid, steps_rewards, steps_alive = [], [], [], [], []
    while running.any():
        rows = world.state.robot_active & running[:, None]  # (B, N)
        robot_obs = flatten_robots(obs, rows)  # (R, ...)
        costs = expert.first_action_costs(robot_obs)  # (R, A)
        labels = np.argmin(costs, axis=1)  # (R,) the controller's actions
        if find_avoidance:
            steps_avoid.append(avoidance_rows(expert, robot_obs, labels))
        else:
            steps_avoid.append(np.zeros(len(labels), bool))
        executed = labels if actor is None else actor(robot_obs)
        actions = np.zeros(rows.shape, np.int64)
        actions[rows] = executed
        result = world.step(actions)
        steps_obs.append(robot_obs)
        steps_labels.append(labels)
        steps_costs.append(costs.astype(np.float32))
        steps_rewards.append(result.reward * reward_scale)  # (B, N)
        steps_alive.append(rows)
        done = running & (result.terminated | result.truncated)
        success[done] = result.encircled[done]
        running &= ~done
        obs = result.obs
    alive = np.stack(steps_alive)  # (T, B, N)
    returns = discounted_returns(np.stack(steps_rewards), alive, gamma)  # (T, B, N)
    demos = Demonstrations(
        obs={k: np.concatenate([o[k] for o in steps_obs]) for k in OBS_KEYS},
        actions=np.concatenate(steps_labels).astype(np.int64),
        returns=returns[alive].astype(np.float32),  # (T, B, N) -> (R,) in the same (step, world, robot) order
        avoid=np.concatenate(steps_avoid),
        costs=np.concatenate(steps_costs),
    )
    return demos, float(success.mean())


def fit(
    module: Any, data: Demonstrations, params: ImitationParams, optimizer: Any, rng: np.random.Generator
) -> dict[str, float]:
    """``params.epochs`` passes of minibatch Adam over ``data``; returns the last epoch's mean losses and
    the share of rows whose greedy action matches the label (with ``params.obstacle_weight`` != 1 also that
    share on the avoidance rows, ``obstacle_agreement``, and their share of all rows, ``obstacle_rows``).

    The action cross-entropy of a minibatch is its rows' mean, weighted by ``obstacle_weight`` on the
    avoidance rows and 1 elsewhere. Its target is the label, or with ``params.label_temperature`` > 0 the
    soft target :func:`soft_targets` of the plan costs; agreement is always with the label."""

    module.train()
    tensors = {k: torch.from_numpy(v) for k, v in data.obs.items()}
    actions = torch.from_numpy(data.actions)
    returns = torch.from_numpy(data.returns)
    weights = torch.from_numpy(np.where(data.avoid, params.obstacle_weight, 1.0).astype(np.float32))  # (R,)
    avoid = torch.from_numpy(data.avoid)
    soft = params.label_temperature > 0.0
    targets = torch.from_numpy(soft_targets(data.costs, params.label_temperature)) if soft else None  # (R, A)
    stats: dict[str, float] = {}
    for _ in range(params.epochs):
        order = torch.from_numpy(rng.permutation(len(data)))
        sums = {"action_loss": 0.0, "value_loss": 0.0, "agreement": 0.0, "obstacle_agreement": 0.0}
        for start in range(0, len(data), params.minibatch_size):
            index = order[start : start + params.minibatch_size]
            batch = {"obs": {k: v[index] for k, v in tensors.items()}}
            out = module.forward_train(batch)
            logits = out["action_dist_inputs"]  # (b, n_actions)
            values = module.compute_values(batch, embeddings=out["embeddings"])  # (b,)
            w = weights[index]  # (b,)
            if targets is None:
                row_loss = F.cross_entropy(logits, actions[index], reduction="none")  # (b,)
            else:
                row_loss = -(targets[index] * F.log_softmax(logits, dim=-1)).sum(-1)  # (b,)
            action_loss = (row_loss * w).sum() / w.sum()
            value_loss = F.mse_loss(values, returns[index])
            loss = action_loss + params.value_loss_coeff * value_loss
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(module.parameters(), 0.5)
            optimizer.step()
            weight = len(index)
            sums["action_loss"] += action_loss.item() * weight
            sums["value_loss"] += value_loss.item() * weight
            agree = logits.argmax(-1) == actions[index]  # (b,)
            sums["agreement"] += agree.sum().item()
            sums["obstacle_agreement"] += (agree & avoid[index]).sum().item()
        stats = {k: v / len(data) for k, v in sums.items() if k != "obstacle_agreement"}
        if params.obstacle_weight != 1.0:
            rows = int(data.avoid.sum())
            stats["obstacle_agreement"] = sums["obstacle_agreement"] / max(rows, 1)
            stats["obstacle_rows"] = rows / len(data)
    module.eval()
    return stats


def starting_policy(env: EnvConfig, path: str | Path) -> Any:
    """Load the trained policy at ``path`` (checkpoint or module dir) for :func:`imitate` to continue.

    A module with fewer actions than ``env``'s task (four pushes into a task with the no-op or short
    pushes) is widened first (:func:`rllib_encircle.offline.widen.widen_actions`): it acts greedily as
    before, and the new actions start just below the ones they are copied from.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: no module there, or it has actions that ``env``'s task lacks.
    """
    policy = load_policy(path)
    wanted = int(action_space(env).n)
    if policy.n_actions > wanted:
        raise ValueError(f"--init {str(path)!r} has {policy.n_actions} actions; this task has {wanted}")
    if policy.n_actions < wanted:
        policy = widen_actions(policy, env)
    return policy


def imitate(
    params: ImitationParams,
    out_dir: str | Path,
    log: Callable[[str], None] = print,
    init: Any | None = None,
) -> dict[str, Any]:
    """Clone the scripted controller into a module (with DAgger rounds) and save it to ``out_dir``.

    Args:
        params: what to imitate and how long.
        out_dir: the module dir to write.
        log: receives one line per finished round.
        init: a :class:`LearnedPolicy` whose module is trained on instead of fresh weights, e.g. an
            earlier clone continued on other team sizes (:func:`starting_policy` loads and checks one).

    Returns:
        A summary: per round the rows gathered, the acting policy's success per task (team size, and
        speed when there are several), the fit's losses and agreement; also written to
        ``out_dir/imitation.json``. The module dir is written
        after every round, so an interrupted run keeps its last finished round.
    """

    fresh = build_module(params.env, params.model_config, seed=params.seed) if init is None else None
    policy = LearnedPolicy(fresh) if init is None else init
    module = policy.module
    optimizer = torch.optim.Adam(module.parameters(), lr=params.lr)
    rng = np.random.default_rng(params.seed)
    parts: list[Demonstrations] = []
    rounds: list[dict[str, Any]] = []
    summary = {
        "params": _params_dict(params),
        "init": None if init is None else str(policy.source),
        "rounds": rounds,  # filled in as they finish
    }
    teacher = ScriptedParams.from_dict(params.teacher_params, "teacher_params")
    one_speed = len(params.target_speeds) == 1
    tasks = {  # name in the summary -> task; with one speed, task k is team size k (the seeds of earlier runs)
        (f"n{n}" if one_speed else f"v{v:g} n{n}"): params.env.replace(n_robots=n, target_speed=v)
        for v in params.target_speeds
        for n in params.team_sizes
    }
    for round_index in range(params.rounds):
        t0 = time.perf_counter()
        actor = None if round_index == 0 else policy.compute_actions
        success = {}
        for k, (name, task) in enumerate(tasks.items()):
            seed = params.seed * 1_000_003 + round_index * 1009 + k
            demos, success[name] = collect(
                actor,
                task,
                params.episodes,
                seed,
                params.gamma,
                params.reward_scale,
                params.obstacle_weight != 1.0,
                teacher,
            )
            parts.append(demos)
        data = Demonstrations.concatenate(parts)
        fitted = fit(module, data, params, optimizer, rng)
        row = {
            "round": round_index,
            "acting": "scripted" if actor is None else "module (greedy)",
            "rows": len(data),
            "success_by_task": success,
            **fitted,
            "seconds": round(time.perf_counter() - t0, 1),
        }
        rounds.append(row)
        # Saved after every round: an interrupted run keeps the module of its last finished round.
        save_module(module, params.env, out_dir, summary)
        shown = " ".join(f"{name}={100 * rate:.0f}%" for name, rate in success.items())
        avoidance = (
            f" ({100 * fitted['obstacle_agreement']:.1f}% on the {100 * fitted['obstacle_rows']:.1f}% avoidance rows)"
            if "obstacle_agreement" in fitted
            else ""
        )
        log(
            f"round {round_index} ({row['acting']}): {shown} | {len(data)} rows, agreement "
            f"{100 * fitted['agreement']:.1f}%{avoidance}, action loss {fitted['action_loss']:.3f}, "
            f"value loss {fitted['value_loss']:.4f}, {row['seconds']} s"
        )
    return summary


def _params_dict(params: ImitationParams) -> dict[str, Any]:
    """JSON-safe dict of the params (the env as its fields)."""
    data = {f.name: getattr(params, f.name) for f in dataclasses.fields(params) if f.name != "env"}
    data["team_sizes"] = list(params.team_sizes)
    data["target_speeds"] = list(params.target_speeds)
    data["env"] = params.env.to_dict()
    return data


def save_module(module: Any, env: EnvConfig, out_dir: str | Path, summary: dict[str, Any]) -> Path:
    """Write ``module`` as a module dir (RLlib's format) with ``config.json`` (the env, as a stage module
    has) and ``imitation.json`` (``summary``); written beside and renamed, so a kill leaves no half dir."""

    files = {
        "config.json": json.dumps({"env": env.to_dict(), "explore": False}, indent=2) + "\n",
        "imitation.json": json.dumps(summary, indent=2, allow_nan=False) + "\n",
    }
    return write_module_dir(module, out_dir, files)
