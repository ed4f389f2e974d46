"""Give a trained module more actions: a four-action (or five-action) policy continued with short pushes.

A module trained with the paper's four axis pushes cannot act in a task with the no-op or the short pushes
(``env.noop_action``, ``env.fine_actions``): its actor head has one output row per action. :func:`widen_actions`
builds the same module for the larger action set and copies every weight, the actor's output rows included, to
the action they belong to. Each new action's row starts as the row of its nearest old action, lowered by
``offset`` (a short push: its full push's row; the no-op: the mean of the full pushes' rows), so

- the greedy action of every observation is the old one (each new logit is below some old logit), and
- under sampling, a new action starts with ``exp(-offset)`` of its source action's odds.

An imitation round (``encircle imitate --init``) or the teacher term then teaches the module when to use them.
Row layout per action set (``rllib_encircle.sim.physics.action_table``): the four full pushes +x, -x, +y, -y;
then the no-op when ``noop_action``; then the four short pushes along the same axes when ``fine_actions``.
"""

from __future__ import annotations

from typing import Any

import torch

from rllib_encircle.offline.module_dir import build_module
from rllib_encircle.policies.learned import LearnedPolicy
from rllib_encircle.sim.config import EnvConfig

FULL = ("full+x", "full-x", "full+y", "full-y")
SHORT = ("short+x", "short-x", "short+y", "short-y")
NOOP = "noop"

WIDEN_OFFSET = 2.0
"""How far (in logits) a new action starts below the action it is copied from: odds of e^-2 = 0.14 of it."""

ACTOR_OUT = "actor.net.2"
"""The actor head's output layer in the module's state dict (``ActorHead``: Linear, activation, Linear)."""


def action_roles(noop_action: bool, fine_actions: bool) -> tuple[str, ...]:
    """The action of each output row of a module with this action set, in the env's order.

    Example:
        >>> action_roles(True, False)
        ('full+x', 'full-x', 'full+y', 'full-y', 'noop')
    """
    return FULL + ((NOOP,) if noop_action else ()) + (SHORT if fine_actions else ())


def roles_of_size(n_actions: int) -> tuple[str, ...]:
    """The row roles of a module with ``n_actions`` outputs: 4, 5, 8 and 9 name one action set each.

    Raises:
        ValueError: no action set has that many actions.
    """
    sets = [action_roles(noop, fine) for noop in (False, True) for fine in (False, True)]
    by_size = {len(roles): roles for roles in sets}
    if n_actions not in by_size:
        raise ValueError(f"a module with {n_actions} actions matches no action set (4, 5, 8 or 9 actions)")
    return by_size[n_actions]


def widen_actions(policy: Any, env: EnvConfig, offset: float = WIDEN_OFFSET) -> Any:
    """The ``LearnedPolicy`` of ``policy``'s module rebuilt with ``env``'s (larger) action set.

    Args:
        policy: a ``LearnedPolicy`` whose action set is a subset of ``env``'s.
        env: the task; its ``n_actions`` is the new module's.
        offset: how far below its source row a new action's logit starts (>= 0).

    Returns:
        A new ``LearnedPolicy`` (same ``source``) whose logits on any observation (R, A_new) are the old
        logits (R, A_old) at the old actions' rows and ``source row - offset`` at the new ones.

    Raises:
        ValueError: ``offset`` < 0, or ``env`` lacks one of the module's actions (a narrower set).
    """

    if not offset >= 0:
        raise ValueError(f"offset={offset} is out of range [0, inf)")
    old_roles = roles_of_size(policy.n_actions)
    new_roles = action_roles(env.noop_action, env.fine_actions)
    lost = [role for role in old_roles if role not in new_roles]
    if lost:
        raise ValueError(
            f"the module has {policy.n_actions} actions, the task {env.n_actions}: the task's action set "
            f"({env.action_set!r}) lacks {lost}; a module can only gain actions"
        )
    model_config = dict(policy.module.model_config)
    wide = build_module(env, model_config)  # no weight depends on the padding sizes
    state = policy.module.state_dict()
    weight, bias = state[f"{ACTOR_OUT}.weight"], state[f"{ACTOR_OUT}.bias"]  # (A_old, H), (A_old,)
    rows = {role: (weight[i], bias[i]) for i, role in enumerate(old_roles)}
    full_weight = torch.stack([rows[role][0] for role in FULL]).mean(0)
    full_bias = torch.stack([rows[role][1] for role in FULL]).mean(0)
    new_weight, new_bias = [], []
    for role in new_roles:
        if role in rows:
            w, b = rows[role]
        elif role == NOOP:
            w, b = full_weight, full_bias - offset
        else:  # a short push: its full push's row
            w, b = rows[FULL[SHORT.index(role)]]
            b = b - offset
        new_weight.append(w)
        new_bias.append(b)
    state = {**state, f"{ACTOR_OUT}.weight": torch.stack(new_weight), f"{ACTOR_OUT}.bias": torch.stack(new_bias)}
    wide.load_state_dict(state)
    return LearnedPolicy(wide, source=policy.source)
