"""The team env runner: B worlds of the batched simulator stepped as one, one module pass per step.

RLlib's ``MultiAgentEnvRunner`` steps one ``MultiAgentEnv`` per sub-env, keeps a ``MultiAgentEpisode`` of
per-agent dicts for each, and runs its connectors on every step: at n = 8 the simulator is 22 % of its
``sample()`` and the module 9 % (``docs/results.md``, "The RL loop"). :class:`TeamEnvRunner` (RLlib's
``env_runner_cls`` extension point) drives :class:`~rllib_encircle.sim.world.EncircleWorld` with
``num_envs_per_env_runner`` worlds directly:

- every step, one forward pass of the shared module over the live robots of all B worlds gives the
  logits, the sampled actions and their log-probabilities, and the values (from the same embeddings);
- observations, actions, log-probabilities, logits, values and rewards go into arrays of shape
  (T, B, N, ...) preallocated for the rollout; worlds whose episode ended reset in place (with the
  curriculum's task, or with probability p an earlier stage's: rehearsal, per world);
- at the rollout's end the runner computes GAE over the (T, B, N) arrays (:mod:`.gae`) and hands the
  live rows as one :class:`TeamRollout`; :func:`team_batch` concatenates the rollouts of all runners
  into the learner's train batch, with RLlib's column names, in one ``MultiAgentBatch``.

Each robot's trajectory is its own sequence of rows, as in RLlib's path, where each agent is its own
single-agent episode of the shared module. Rewards are multiplied by ``reward_scale`` as the training
env does (:mod:`.scaled_env`); the episode metrics (:mod:`.callbacks` keys) use the unscaled ones.

:class:`~rllib_encircle.training.algorithm.EncirclePPO` calls ``sample()`` on every runner and updates the
learners from :func:`team_batch`; the reference path (``env_runners.runner: rllib``) keeps RLlib's own
runner on the ``MultiAgentEnv``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import ray
import torch
from gymnasium import spaces as gym_spaces
from ray.rllib.callbacks.utils import make_callback
from ray.rllib.core import COMPONENT_RL_MODULE
from ray.rllib.core.columns import Columns
from ray.rllib.env import INPUT_ENV_SINGLE_SPACES, INPUT_ENV_SPACES
from ray.rllib.env.env_runner import EnvRunner
from ray.rllib.evaluation.postprocessing import Postprocessing
from ray.rllib.policy.sample_batch import MultiAgentBatch, SampleBatch
from ray.rllib.utils import force_list
from ray.rllib.utils.checkpoints import Checkpointable
from ray.rllib.utils.metrics import (
    EPISODE_LEN_MEAN,
    EPISODE_RETURN_MEAN,
    NUM_AGENT_STEPS_SAMPLED,
    NUM_AGENT_STEPS_SAMPLED_LIFETIME,
    NUM_ENV_STEPS_SAMPLED,
    NUM_ENV_STEPS_SAMPLED_LIFETIME,
    NUM_EPISODES,
    NUM_EPISODES_LIFETIME,
    NUM_MODULE_STEPS_SAMPLED,
    NUM_MODULE_STEPS_SAMPLED_LIFETIME,
    WEIGHTS_SEQ_NO,
)

from rllib_encircle.envs import common
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.world import EncircleWorld, Task
from rllib_encircle.training import callbacks as keys
from rllib_encircle.training.gae import standardize, value_targets
from rllib_encircle.training.rehearsal import REHEARSAL_KEY
from rllib_encircle.training.scaled_env import REWARD_SCALE_KEY

_SEED_SALT = 0x7EA4
"""Mixed into the runner's seed for the rehearsal draws, so they do not repeat the world's own stream."""
ROW_KEYS = ("step", "world", "slot")
"""Columns of :attr:`TeamRollout.rows`: each row's step in the rollout, world and robot slot."""


@dataclass
class TeamRollout:
    """The live rows of one rollout of T steps x B worlds, time-major (step, world, slot order).

    Attributes:
        columns: RLlib's train-batch columns: ``obs`` (dict of (R, ...) float32), ``actions`` (R,),
            ``action_logp`` (R,), ``action_dist_inputs`` (R, A), ``vf_preds`` (R,), ``rewards`` (R,)
            scaled, ``terminateds`` / ``truncateds`` (R,) bool (this step ended the robot's episode that
            way), ``value_targets`` (R,) and ``advantages`` (R,) *before* standardization.
        rows: (R,) int arrays ``step``, ``world``, ``slot`` (:data:`ROW_KEYS`).
        num_env_steps: T x B.
    """

    columns: dict[str, Any]
    rows: dict[str, np.ndarray]
    num_env_steps: int

    def env_steps(self) -> int:
        """T x B, as RLlib's episodes count them (``on_sample_end`` callbacks may call it)."""
        return self.num_env_steps

    def agent_steps(self) -> int:
        """R, the robot steps of the rollout."""
        return len(self.columns[Columns.ACTIONS])


def team_batch(rollouts: Sequence[TeamRollout], module_id: str) -> MultiAgentBatch:
    """The learner's train batch from the rollouts of all runners: columns concatenated, advantages
    standardized over the whole batch (as RLlib does per module), as numpy (the learner moves them).

    Returns:
        A ``MultiAgentBatch`` with one ``SampleBatch`` under ``module_id`` and the env steps of all
        rollouts.
    """
    if not rollouts:
        raise ValueError("team_batch needs at least one rollout")
    cols = [r.columns for r in rollouts]
    obs = {k: np.concatenate([c[Columns.OBS][k] for c in cols]) for k in cols[0][Columns.OBS]}
    data: dict[str, Any] = {Columns.OBS: obs}
    for key in (Columns.ACTIONS, Columns.ACTION_LOGP, Columns.ACTION_DIST_INPUTS, Postprocessing.VALUE_TARGETS):
        data[key] = np.concatenate([c[key] for c in cols])
    data[Postprocessing.ADVANTAGES] = standardize(np.concatenate([c[Postprocessing.ADVANTAGES] for c in cols]))
    env_steps = sum(r.env_steps() for r in rollouts)
    return MultiAgentBatch({module_id: SampleBatch(data)}, env_steps=env_steps)


def sample_rollouts(group: Any, env_steps: int) -> tuple[list[TeamRollout], list[Any]]:
    """At least ``env_steps`` env steps from the healthy team runners of ``group`` (an ``EnvRunnerGroup``),
    split evenly; the local runner samples when there are no remote ones.

    A runner that dies is skipped and the healthy ones sample the rest. With none healthy it returns
    what it has (maybe nothing): RLlib restores dead runners at the start of the next iteration, where
    the curriculum's hook gives them the stage's task again (a runner brought back here would not get it).

    Returns:
        The rollouts and each sampling runner's reduced metrics.
    """
    rollouts: list[TeamRollout] = []
    metrics: list[Any] = []
    if group.num_remote_env_runners() == 0:
        runner = group.local_env_runner
        rollouts = runner.sample(num_timesteps=env_steps)
        return rollouts, [runner.get_metrics()]
    while sum(r.env_steps() for r in rollouts) < env_steps:
        healthy = group.num_healthy_remote_workers()
        if healthy == 0:
            break
        per = math.ceil((env_steps - sum(r.env_steps() for r in rollouts)) / healthy)
        results = group.foreach_env_runner(
            lambda r, n=per: (r.sample(num_timesteps=n), r.get_metrics()), local_env_runner=False
        )
        for sampled, reduced in results:
            rollouts.extend(sampled)
            metrics.append(reduced)
    return rollouts, metrics


def draw_tasks(
    rng: np.random.Generator, stage: Task, earlier: Sequence[Task], probability: float, count: int
) -> tuple[list[Task], np.ndarray]:
    """The tasks of ``count`` new episodes: each an earlier stage's (uniformly) with ``probability``,
    else the stage's; with the (count,) bool mask of the rehearsed ones."""
    if not earlier or probability <= 0:
        return [stage] * count, np.zeros(count, bool)
    rehearsed = rng.random(count) < probability
    picks = rng.integers(len(earlier), size=count)
    return [earlier[int(p)] if r else stage for r, p in zip(rehearsed, picks, strict=True)], rehearsed


class TeamEnvRunner(EnvRunner, Checkpointable):
    """RLlib env runner over ``num_envs_per_env_runner`` batched worlds (see the module docstring).

    ``env_config`` is the training env's: :class:`EnvConfig` fields plus ``reward_scale`` and
    ``rehearsal``. The curriculum changes the task with :meth:`set_encircle_task`; running episodes keep
    theirs. ``sample()`` returns a one-element list holding a :class:`TeamRollout`.
    """

    def __init__(self, config: Any, **kwargs: Any) -> None:
        super().__init__(config=config, **kwargs)
        self._callbacks = [cls() for cls in force_list(self.config.callbacks_class)]
        fields = dict(self.config.env_config or {})
        scale = fields.pop(REWARD_SCALE_KEY, 1.0)
        rehearse = fields.pop(REHEARSAL_KEY, None) or {}
        self.env_config = EnvConfig.from_kwargs(**fields)
        self.reward_scale = float(scale)
        self.module_ids = sorted(self.config.policies)
        if len(self.module_ids) != 1:
            raise ValueError(f"TeamEnvRunner runs one shared module, the config has {self.module_ids}")
        self.module_id = self.module_ids[0]
        self.world: EncircleWorld | None = None
        self.stage_task = Task(self.env_config.n_robots, self.env_config.n_obstacles, self.env_config.target_speed)
        self.earlier: list[Task] = []
        self.probability = 0.0
        self._weights_seq_no = 0
        self._rng = np.random.default_rng((self._seed or 0, _SEED_SALT))
        if rehearse:
            self.set_encircle_task({}, rehearse["tasks"], rehearse["probability"])
        if (
            self.worker_index is None
            or self.worker_index > 0
            or self.config.create_env_on_local_worker
            or self.config.num_env_runners == 0
        ):
            self.make_env()
        self.module: Any = None
        self.make_module()

    # ----------------------------------------------------------------------------------- set-up
    def make_env(self) -> None:
        """(Re)build the B worlds at the stage's task; they reset at the next ``sample()``."""
        b = int(self.config.num_envs_per_env_runner)
        self.world = EncircleWorld(self.env_config, num_worlds=b, seed=self._seed)
        self.world.task = self.stage_task
        self._obs: dict[str, np.ndarray] | None = None
        self._world_tasks: list[Task] = [self.stage_task] * b
        self._world_rehearsed = np.zeros(b, bool)
        self._ep_collided = np.zeros(b, bool)
        self._ep_reward = np.zeros(b)
        self._ep_return = np.zeros(b)
        self._ep_steps = np.zeros(b, np.int64)
        # RLlib reads ``env`` to tell a sampling runner from an idle local one (hinted as a gym env).
        self.env = self.world  # type: ignore[assignment]

    def make_module(self) -> None:
        """The shared module with its value head (the runner computes the values GAE needs)."""
        spec = self.config.get_multi_rl_module_spec(spaces=self.get_spaces(), inference_only=False)
        self.module = spec.build()

    def get_spaces(self) -> dict[str, Any]:
        """The env's per-agent spaces and the module's (obs, action) spaces, without building an env."""
        obs_space, act_space = common.observation_space(self.env_config), common.action_space(self.env_config)
        agents = [common.agent_id(i) for i in range(self.env_config.max_robots)]
        env_spaces = (
            gym_spaces.Dict(dict.fromkeys(agents, obs_space)),
            gym_spaces.Dict(dict.fromkeys(agents, act_space)),
        )
        return {
            INPUT_ENV_SPACES: env_spaces,
            INPUT_ENV_SINGLE_SPACES: env_spaces,
            self.module_id: (obs_space, act_space),
        }

    def set_encircle_task(
        self, task: Mapping[str, Any], earlier: Sequence[Mapping[str, Any]] = (), probability: float = 0.0
    ) -> int:
        """New episodes take ``task`` (fields of :class:`Task`; missing ones keep the stage's), or with
        ``probability`` one of ``earlier`` (rehearsal). Validated against the env config.

        Returns:
            The number of worlds that will take it (0 on a runner without worlds).
        """

        def checked(t: Mapping[str, Any], base: Task) -> Task:
            env = self.env_config.replace(
                n_robots=t.get("n_robots", base.n_robots),
                n_obstacles=t.get("n_obstacles", base.n_obstacles),
                target_speed=t.get("target_speed", base.target_speed),
            )
            return Task(env.n_robots, env.n_obstacles, env.target_speed)

        if isinstance(probability, bool) or not 0 <= probability < 1:
            raise ValueError(f"rehearsal probability={probability!r} is out of range [0, 1)")
        self.stage_task = checked(task, self.stage_task)
        self.earlier = [checked(t, self.stage_task) for t in earlier]
        self.probability = float(probability)
        if self.world is None:
            return 0
        self.world.task = self.stage_task
        return self.world.num_worlds

    # --------------------------------------------------------------------------------- sampling
    def sample(
        self,
        *,
        num_timesteps: int | None = None,
        num_episodes: int | None = None,
        explore: bool | None = None,
        random_actions: bool = False,
        force_reset: bool = False,
        **kwargs: Any,
    ) -> list[TeamRollout]:
        """One rollout of T steps of all B worlds (T x B env steps).

        Args:
            num_timesteps: env steps wanted (T = ceil(num_timesteps / B)); None: the config's rollout
                fragment length per world.
            num_episodes: not supported (the curriculum evaluates on the simulator itself).
            explore: sample actions from the policy (default: the config's ``explore``); False: argmax.
            random_actions: uniform random actions.
            force_reset: start new episodes in every world first.
        """
        if num_episodes is not None:
            raise ValueError("TeamEnvRunner samples time steps, not episodes (num_episodes is not supported)")
        if self.world is None:
            raise RuntimeError("this TeamEnvRunner has no worlds (the local runner while remote ones sample)")
        explore = self.config.explore if explore is None else explore
        b = self.world.num_worlds
        if num_timesteps is None:
            steps = int(self.config.get_rollout_fragment_length(worker_index=self.worker_index or 0))
        else:
            steps = max(1, math.ceil(num_timesteps / b))
        if force_reset or self._obs is None:
            self._obs = self._reset(np.ones(b, bool))
        rollouts = [self._rollout(steps, explore, random_actions)]
        make_callback(
            "on_sample_end",
            callbacks_objects=self._callbacks,
            callbacks_functions=self.config.callbacks_on_sample_end,
            kwargs={"env_runner": self, "metrics_logger": self.metrics, "samples": rollouts},
        )
        return rollouts

    def _reset(self, mask: np.ndarray) -> dict[str, np.ndarray]:
        """Start new episodes in the worlds of ``mask`` (tasks drawn per world); all worlds' observations."""
        assert self.world is not None
        count = int(mask.sum())
        tasks, rehearsed = draw_tasks(self._rng, self.stage_task, self.earlier, self.probability, count)
        index = np.flatnonzero(mask)
        for j, w in enumerate(index):
            self._world_tasks[w] = tasks[j]
        self._world_rehearsed[index] = rehearsed
        self._ep_collided[index] = False
        self._ep_reward[index] = 0.0
        self._ep_return[index] = 0.0
        self._ep_steps[index] = 0
        return self.world.reset(mask=mask, tasks=tasks)

    def _policy(self, obs: dict[str, np.ndarray], explore: bool, random_actions: bool) -> tuple[np.ndarray, ...]:
        """Actions (R,), log-probabilities (R,), logits (R, A) and values (R,) of R robot observations."""
        batch = {Columns.OBS: {k: torch.from_numpy(v) for k, v in obs.items()}}
        module = self.module[self.module_id]
        with torch.no_grad():
            out = module.forward_train(batch)
            logits = out[Columns.ACTION_DIST_INPUTS]
            values = module.compute_values(batch, embeddings=out.get(Columns.EMBEDDINGS))
            dist = module.get_exploration_action_dist_cls().from_logits(logits)
            if random_actions:
                actions = torch.randint(logits.shape[-1], (logits.shape[0],))
            elif explore:
                actions = dist.sample()
            else:
                actions = logits.argmax(dim=-1)
            logp = dist.logp(actions)
        return actions.numpy(), logp.numpy(), logits.numpy(), values.numpy()

    def _values(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """V of R robot observations, (R,)."""
        batch = {Columns.OBS: {k: torch.from_numpy(v) for k, v in obs.items()}}
        with torch.no_grad():
            return self.module[self.module_id].compute_values(batch).numpy()

    def _rollout(self, steps: int, explore: bool, random_actions: bool) -> TeamRollout:
        """Step all worlds ``steps`` times into preallocated (T, B, N, ...) arrays, then GAE."""
        world, obs = self.world, self._obs
        assert world is not None and obs is not None
        b, n = world.num_worlds, self.env_config.max_robots
        a = self.env_config.n_actions
        obs_buf = {k: np.empty((steps, b, n, *v.shape[2:]), np.float32) for k, v in obs.items()}
        active = np.zeros((steps, b, n), bool)
        actions = np.zeros((steps, b, n), np.int64)
        logp = np.zeros((steps, b, n), np.float32)
        logits = np.zeros((steps, b, n, a), np.float32)
        values = np.zeros((steps, b, n), np.float32)
        rewards = np.zeros((steps, b, n), np.float32)
        terminated = np.zeros((steps, b), bool)
        truncated = np.zeros((steps, b), bool)
        bootstrap = np.zeros((steps, b, n), np.float32)
        step_actions = np.zeros((b, n), np.int64)
        for t in range(steps):
            live = world.state.robot_active.copy()  # (B, N)
            active[t] = live
            for k, v in obs.items():
                obs_buf[k][t] = v
            flat = np.flatnonzero(live.reshape(-1))
            rows = {k: obs_buf[k][t].reshape(b * n, *obs_buf[k].shape[3:])[flat] for k in obs_buf}
            act, lp, lg, val = self._policy(rows, explore, random_actions)
            step_actions[:] = 0
            step_actions.reshape(-1)[flat] = act
            actions[t].reshape(-1)[flat] = act
            logp[t].reshape(-1)[flat] = lp
            logits[t].reshape(-1, a)[flat] = lg
            values[t].reshape(-1)[flat] = val
            result = world.step(step_actions)
            rewards[t] = np.where(live, result.reward, 0.0) * self.reward_scale
            terminated[t], truncated[t] = result.terminated, result.truncated
            self._ep_collided |= (result.collided & live).any(axis=1)
            self._ep_reward += np.where(live, result.reward, 0.0).sum(axis=1)
            self._ep_return += rewards[t].sum(axis=1)
            self._ep_steps += 1
            ended = result.terminated | result.truncated
            cut = result.truncated if t < steps - 1 else ~result.terminated  # bootstrap from the next obs
            if cut.any():
                where = np.argwhere(live & cut[:, None])  # (K, 2) world, slot
                picked = {k: v[where[:, 0], where[:, 1]] for k, v in result.obs.items()}
                bootstrap[t][where[:, 0], where[:, 1]] = self._values(picked)
            if ended.any():
                self._log_episodes(np.flatnonzero(ended), result.terminated)
                obs = self._reset(ended)
            else:
                obs = result.obs
        self._obs = obs
        ended_all = terminated | truncated
        ended_all[-1] = True  # the rollout's end is a chunk boundary: bootstrap[-1] holds its values
        targets = value_targets(rewards, values, ended_all, bootstrap, self._gamma, self._lambda)
        where = np.argwhere(active)  # (R, 3) step, world, slot: time-major
        sel = (where[:, 0], where[:, 1], where[:, 2])
        columns: dict[str, Any] = {
            Columns.OBS: {k: v[sel] for k, v in obs_buf.items()},
            Columns.ACTIONS: actions[sel],
            Columns.ACTION_LOGP: logp[sel],
            Columns.ACTION_DIST_INPUTS: logits[sel],
            Columns.VF_PREDS: values[sel],
            Columns.REWARDS: rewards[sel],
            Columns.TERMINATEDS: terminated[where[:, 0], where[:, 1]],
            Columns.TRUNCATEDS: truncated[where[:, 0], where[:, 1]],
            Postprocessing.VALUE_TARGETS: targets[sel],
            Postprocessing.ADVANTAGES: (targets - values)[sel],
        }
        self._log_steps(steps * b, active)
        rows = {"step": where[:, 0], "world": where[:, 1], "slot": where[:, 2]}
        return TeamRollout(columns=columns, rows=rows, num_env_steps=steps * b)

    @property
    def _gamma(self) -> float:
        return float(self.config.gamma)

    @property
    def _lambda(self) -> float:
        return float(self.config.lambda_)  # type: ignore[attr-defined]  # PPOConfig's field, absent from the hints

    # ---------------------------------------------------------------------------------- metrics
    def _log_steps(self, env_steps: int, active: np.ndarray) -> None:
        m = self.metrics
        self.num_env_steps_sampled_lifetime += env_steps
        m.log_value(NUM_ENV_STEPS_SAMPLED, env_steps, reduce="sum")
        m.log_value(NUM_ENV_STEPS_SAMPLED_LIFETIME, env_steps, reduce="lifetime_sum", with_throughput=True)
        per_slot = active.sum(axis=(0, 1))  # (N,)
        for i in np.flatnonzero(per_slot):
            agent = common.agent_id(int(i))
            m.log_value((NUM_AGENT_STEPS_SAMPLED, agent), int(per_slot[i]), reduce="sum")
            m.log_value((NUM_AGENT_STEPS_SAMPLED_LIFETIME, agent), int(per_slot[i]), reduce="lifetime_sum")
        total = int(per_slot.sum())
        m.log_value((NUM_MODULE_STEPS_SAMPLED, self.module_id), total, reduce="sum")
        m.log_value((NUM_MODULE_STEPS_SAMPLED_LIFETIME, self.module_id), total, reduce="lifetime_sum")

    def _log_episodes(self, worlds: np.ndarray, terminated: np.ndarray) -> None:
        """The metrics of the episodes that just ended in ``worlds`` (the keys of :mod:`.callbacks`)."""
        m = self.metrics
        window = int(self.config.metrics_num_episodes_for_smoothing)

        def log(key: str, value: float) -> None:
            m.log_value(key, value, reduce="mean", window=window)

        for w in worlds:
            task = self._world_tasks[w]
            steps = max(int(self._ep_steps[w]), 1)
            success, collided = bool(terminated[w]), bool(self._ep_collided[w])
            log(keys.SUCCESS, float(success))
            log(keys.COLLISION_FREE_SUCCESS, float(success and not collided))
            log(keys.COLLISION, float(collided))
            log(keys.MPR, float(self._ep_reward[w]) / (task.n_robots * steps))
            log(keys.EPISODE_LENGTH, float(steps))
            if success:
                log(keys.MEL, float(steps))
            rehearsed = bool(self._world_rehearsed[w])
            log(keys.REHEARSED, float(rehearsed))
            if not rehearsed:
                log(keys.STAGE_SUCCESS, float(success))
            log(keys.N_ROBOTS, float(task.n_robots))
            log(keys.N_OBSTACLES, float(task.n_obstacles))
            log(keys.TARGET_SPEED, float(task.target_speed))
            log(EPISODE_RETURN_MEAN, float(self._ep_return[w]))
            log(EPISODE_LEN_MEAN, float(steps))
            m.log_value(NUM_EPISODES, 1, reduce="sum")
            m.log_value(NUM_EPISODES_LIFETIME, 1, reduce="lifetime_sum")

    def get_metrics(self) -> Any:
        """The reduced metrics since the last call."""
        return self.metrics.reduce()

    # ------------------------------------------------------------------------------------ state
    def get_state(self, components: Any = None, *, not_components: Any = None, **kwargs: Any) -> dict[str, Any]:
        """Module weights, their sequence number and the lifetime env steps (as RLlib's runners)."""
        state: dict[str, Any] = {NUM_ENV_STEPS_SAMPLED_LIFETIME: self.num_env_steps_sampled_lifetime}
        if self._check_component(COMPONENT_RL_MODULE, components, not_components):
            state[COMPONENT_RL_MODULE] = self.module.get_state(
                components=self._get_subcomponents(COMPONENT_RL_MODULE, components),
                not_components=self._get_subcomponents(COMPONENT_RL_MODULE, not_components),
                **kwargs,
            )
            state[WEIGHTS_SEQ_NO] = self._weights_seq_no
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Take new weights unless they are older than the ones held (RLlib's sequence-number rule)."""
        if COMPONENT_RL_MODULE in state:
            seq = state.get(WEIGHTS_SEQ_NO, 0)
            if seq == 0 or self._weights_seq_no < seq:
                module_state = state[COMPONENT_RL_MODULE]
                if isinstance(module_state, ray.ObjectRef):
                    module_state = ray.get(module_state)
                self.module.set_state(module_state)
            if seq > 0:
                self._weights_seq_no = seq
        if NUM_ENV_STEPS_SAMPLED_LIFETIME in state:
            self.num_env_steps_sampled_lifetime = state[NUM_ENV_STEPS_SAMPLED_LIFETIME]

    def get_ctor_args_and_kwargs(self) -> tuple[tuple, dict[str, Any]]:
        return (), {"config": self.config}

    def get_checkpointable_components(self) -> list[tuple[str, Any]]:
        return [(COMPONENT_RL_MODULE, self.module)]

    def assert_healthy(self) -> None:
        """A sampling runner has its worlds and module."""
        assert self.module is not None and (self.world is not None or self.worker_index == 0)

    def stop(self) -> None:
        """Nothing to release: the worlds are numpy arrays."""
