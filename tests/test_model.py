"""The policy network: shapes, invariances (permutation, padding, K-hop reach), masking, checkpoints.

Real torch, real observations from ``encircle_v0``; modules are built the way RLlib builds them, from the
env's spaces. Every comparison is numeric (logits, atol 1e-5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.rl_module import RLModule

from rllib_encircle.envs import parallel_env
from rllib_encircle.envs.common import action_space, observation_space
from rllib_encircle.models import gacm as gacm_module
from rllib_encircle.models.encircle_module import EncircleRLModule, module_spec
from rllib_encircle.models.fast_forward import padding_extent, team_view_groups
from rllib_encircle.models.gacm import ATTENTIONS, GACM, GACMLayer, masked_softmax
from rllib_encircle.models.nearby import nearby_robots
from rllib_encircle.models.obstacle_lstm import ObstacleLSTM
from rllib_encircle.sim.config import EnvConfig
from rllib_encircle.sim.observe import OBS_KEYS

Obs = dict[str, torch.Tensor]
ATOL = 1e-5


def make_module(
    max_robots: int = 8, max_obstacles: int = 4, seed: int = 0, sharp: bool = True, **model_config
) -> EncircleRLModule:
    """An EncircleRLModule built as RLlib builds it, from the env's spaces.

    ``sharp`` re-initialises the actor's output layer at gain 1 (it starts at 0.01, near-uniform): logits
    of order 1 make an atol of 1e-5 a strict test of the features behind them.
    """
    torch.manual_seed(seed)
    env_config = EnvConfig(max_robots=max_robots, max_obstacles=max_obstacles, n_obstacles=min(2, max_obstacles))
    module = EncircleRLModule(
        observation_space=observation_space(env_config),
        action_space=action_space(env_config),
        model_config=model_config,
    )
    if sharp:
        torch.nn.init.orthogonal_(module.actor.net[-1].weight, gain=1.0)
    return module


def env_batch(n_robots: int = 4, n_obstacles: int = 2, episodes: int = 3, steps: int = 5, **config) -> Obs:
    """Real observations of every robot over a few random-action steps, stacked into (B, ...) tensors."""
    env = parallel_env(n_robots=n_robots, n_obstacles=n_obstacles, **config)
    rng = np.random.default_rng(0)
    rows = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=episode)
        rows += list(obs.values())
        for _ in range(steps):
            obs, _, term, trunc, _ = env.step({a: int(rng.integers(4)) for a in env.agents})
            rows += list(obs.values())
            if any(term.values()) or any(trunc.values()):
                break
    return {k: torch.from_numpy(np.stack([r[k] for r in rows])) for k in rows[0]}


def chain_obs(n_max: int = 8, m_max: int = 2, seed: int = 0) -> Obs:
    """One team view seen by robot 0: a chain 0-1-2-3-4, a separate pair 5-6, row 7 padding.

    Every real row has random state and one obstacle; the padding row is zero, as the env makes it.
    """
    g = torch.Generator().manual_seed(seed)
    real = 7
    robots = torch.zeros(1, n_max, 5)
    robots[0, :real] = torch.randn(real, 5, generator=g)
    obstacles = torch.zeros(1, n_max, m_max, 4)
    obstacles[0, :real, 0] = torch.randn(real, 4, generator=g)
    obstacle_mask = torch.zeros(1, n_max, m_max)
    obstacle_mask[0, :real, 0] = 1.0
    adjacency = torch.zeros(1, n_max, n_max)
    for i, j in [(0, 1), (1, 2), (2, 3), (3, 4), (5, 6)]:
        adjacency[0, i, j] = adjacency[0, j, i] = 1.0
    robot_mask = torch.zeros(1, n_max)
    robot_mask[0, :real] = 1.0
    self_index = torch.zeros(1, n_max)
    self_index[0, 0] = 1.0
    return {
        "target": torch.randn(1, 4, generator=g),
        "robots": robots,
        "obstacles": obstacles,
        "obstacle_mask": obstacle_mask,
        "robot_mask": robot_mask,
        "adjacency": adjacency,
        "self_index": self_index,
    }


def logits(module: EncircleRLModule, obs: Obs) -> torch.Tensor:
    with torch.no_grad():
        return module.forward_inference({Columns.OBS: obs})[Columns.ACTION_DIST_INPUTS]


def pad(obs: Obs, n_max: int, m_max: int) -> Obs:
    """The same observations zero-padded to N_max robot rows and M_max obstacle slots."""
    b, n, m, _ = obs["obstacles"].shape
    out = {"target": obs["target"]}
    for key, value in obs.items():
        if key == "target":
            continue
        shape = {
            "robots": (b, n_max, 5),
            "obstacles": (b, n_max, m_max, 4),
            "obstacle_mask": (b, n_max, m_max),
            "robot_mask": (b, n_max),
            "adjacency": (b, n_max, n_max),
            "self_index": (b, n_max),
        }[key]
        padded = torch.zeros(shape)
        padded[tuple(slice(0, s) for s in value.shape)] = value
        out[key] = padded
    return out


def permute(obs: Obs, perm: torch.Tensor) -> Obs:
    """Relabel the robot rows: new row r holds old row perm[r]."""
    out = {k: v[:, perm] for k, v in obs.items() if k != "target"}
    out["adjacency"] = out["adjacency"][:, :, perm]
    out["target"] = obs["target"]
    return out


def assert_close(a: torch.Tensor, b: torch.Tensor, what: str) -> None:
    err = (a - b).abs().max().item()
    assert err <= ATOL, f"{what}: expected max |diff| <= {ATOL}, got {err}"


# ---------------------------------------------------------------- shapes and the RLlib API


def test_output_shapes_and_values_api():
    module = make_module()
    obs = env_batch()
    b = obs["robots"].shape[0]
    for forward in (module.forward_inference, module.forward_exploration):
        out = forward({Columns.OBS: obs})
        assert out[Columns.ACTION_DIST_INPUTS].shape == (b, 4), "logits must be (B, n_actions)"
        assert Columns.EMBEDDINGS not in out, "embeddings would be stored in episodes by the env runner"
    train = module.forward_train({Columns.OBS: obs})
    assert train[Columns.ACTION_DIST_INPUTS].shape == (b, 4)
    assert train[Columns.EMBEDDINGS].shape == (b, 32 + 128), "s^l = [s_jn (32) | h~ (128)]"
    values = module.compute_values({Columns.OBS: obs}, train[Columns.EMBEDDINGS])
    assert values.shape == (b,), f"compute_values must return (B,), got {tuple(values.shape)}"
    assert_close(values, module.compute_values({Columns.OBS: obs}), "values from reused embeddings")


def test_greedy_inference_on_real_observations_drives_the_env():
    module = make_module()
    env = parallel_env(n_robots=4, n_obstacles=2)
    obs, _ = env.reset(seed=7)
    for _ in range(3):
        batch = {k: torch.from_numpy(np.stack([obs[a][k] for a in env.agents])) for k in obs[env.agents[0]]}
        out = logits(module, batch)
        assert out.shape == (4, 4) and torch.isfinite(out).all()
        actions = out.argmax(dim=-1)
        obs, *_ = env.step({a: int(actions[i]) for i, a in enumerate(env.agents)})


@pytest.mark.parametrize("frame", ["world", "target"])
def test_real_observations_of_both_frames_give_finite_outputs(frame):
    module = make_module()
    obs = env_batch(frame=frame)
    train = module.forward_train({Columns.OBS: obs})
    loss = train[Columns.ACTION_DIST_INPUTS].logsumexp(-1).sum() + module.compute_values({Columns.OBS: obs}).sum()
    loss.backward()
    assert torch.isfinite(train[Columns.ACTION_DIST_INPUTS]).all()
    assert all(torch.isfinite(p.grad).all() for p in module.parameters() if p.grad is not None)


def test_initial_policy_is_near_uniform():
    probs = torch.softmax(logits(make_module(sharp=False), env_batch()), dim=-1)
    assert (probs - 0.25).abs().max() < 0.05, "the actor's output layer starts with a small gain"


def test_parameter_count_of_the_paper_sizes():
    module = make_module()
    counts = {name: sum(p.numel() for p in part.parameters()) for name, part in module.named_children()}
    # LSTM 4->10: 4*10*(4+10) + 2*40 = 640; Encoder 4*20+20; Process 35*32+32; Broadcast 32*128+128.
    assert counts["encoder"] == 640 + 100 + 1152 + 4224
    # One shared GACM layer: W 128*128, a 256, F 256*128+128.
    assert counts["gacm"] == 128 * 128 + 256 + 256 * 128 + 128
    assert counts["actor"] == 160 * 128 + 128 + 128 * 4 + 4
    assert counts["critic"] == 160 * 128 + 128 + 128 + 1
    # Dynamic attention (gatv2, A = 32): a of A and [U ‖ V] of 2A x H instead of a of 2H.
    dynamic = make_module(gacm_attention="gatv2")
    assert sum(p.numel() for p in dynamic.gacm.parameters()) == counts["gacm"] - 256 + 32 + 2 * 32 * 128


def _attention_weights(layer: GACMLayer, h: torch.Tensor, monkeypatch: pytest.MonkeyPatch) -> torch.Tensor:
    """(N, N) alpha of one GACM layer on one fully connected team of N rows h (N, H), read by a spy."""
    n = h.shape[0]
    edges = ~torch.eye(n, dtype=torch.bool)[None]
    seen: list[torch.Tensor] = []
    original = gacm_module.masked_softmax

    def spy(scores: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        seen.append(original(scores, mask))
        return seen[-1]

    with monkeypatch.context() as patch:
        patch.setattr(gacm_module, "masked_softmax", spy)
        layer(h, torch.arange(n), edges)
    return seen[0][0]


def _rankings_agree(alpha: torch.Tensor) -> bool:
    """Whether every two queries i, k of (N, N) attention weights order the rows other than i and k alike."""
    n = alpha.shape[0]
    for i in range(n):
        for k in range(i + 1, n):
            rows = [j for j in range(n) if j not in (i, k)]
            if torch.argsort(alpha[i, rows]).tolist() != torch.argsort(alpha[k, rows]).tolist():
                return False
    return True


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_papers_attention_ranks_every_robots_neighbours_alike_and_gatv2_does_not(seed, monkeypatch):
    """GAT's logits LeakyReLU(a1.E^i + a2.E^j) increase with a2.E^j whatever i is: every robot orders the
    others alike, so none can weigh its own bearing-neighbours above the rest. GATv2's can differ."""
    torch.manual_seed(seed)
    h = torch.randn(6, 16)
    alphas = {}
    for kind in ATTENTIONS:
        torch.manual_seed(seed)
        alphas[kind] = _attention_weights(GACMLayer(hidden_size=16, attention=kind, attention_hidden=8), h, monkeypatch)
        assert torch.allclose(alphas[kind].sum(1), torch.ones(6)) and (alphas[kind].diagonal() == 0).all()
    assert _rankings_agree(alphas["gat"]), "the paper's attention is static"
    assert not _rankings_agree(alphas["gatv2"]), "gatv2's queries order the other rows differently"


# ---------------------------------------------------------------- invariances


@pytest.mark.parametrize("attention", ATTENTIONS)
@pytest.mark.parametrize("shared", [True, False])
def test_permuting_robot_rows_changes_nothing(shared, attention):
    module = make_module(gacm_shared_weights=shared, gacm_attention=attention)
    obs = env_batch(n_robots=5, n_obstacles=3)
    perm = torch.randperm(8, generator=torch.Generator().manual_seed(1))
    assert_close(logits(module, permute(obs, perm)), logits(module, obs), "logits after a row permutation")


@pytest.mark.parametrize("attention", ATTENTIONS)
@pytest.mark.parametrize("fast_forward", [True, False])
def test_extra_padding_changes_nothing(fast_forward, attention):
    module = make_module(fast_forward=fast_forward, gacm_attention=attention)
    obs = env_batch(n_robots=6, n_obstacles=3)
    assert obs["robots"].shape[1:] == (8, 5) and obs["obstacles"].shape[2] == 4
    reference = logits(module, obs)
    assert_close(logits(module, pad(obs, 12, 6)), reference, "logits padded from (8, 4) to (12, 6)")
    # Padding rows placed first instead of last, so trimming cannot drop them: masking alone must hold.
    perm = torch.cat([torch.arange(8, 12), torch.arange(8)])
    assert_close(logits(module, permute(pad(obs, 12, 4), perm)), reference, "logits with leading padding rows")


@pytest.mark.parametrize("nearby_hidden", [0, 16])
def test_the_fast_forward_pass_equals_the_papers_pass(nearby_hidden):
    obs = env_batch(n_robots=3, n_obstacles=1)
    fast = make_module(fast_forward=True, nearby_hidden=nearby_hidden)
    paper = make_module(fast_forward=False, nearby_hidden=nearby_hidden)
    assert_close(logits(fast, obs), logits(paper, obs), "fast_forward on vs the paper's pass")


def test_policy_trained_at_eight_robots_drives_sixteen():
    module = make_module(max_robots=8)
    obs = env_batch(n_robots=12, n_obstacles=2, max_robots=16)
    assert obs["robots"].shape[1] == 16
    out = logits(module, obs)
    assert out.shape == (obs["robots"].shape[0], 4) and torch.isfinite(out).all()


# ---------------------------------------------------------------- masking and K-hop reach


@pytest.mark.parametrize("attention", ATTENTIONS)
@pytest.mark.parametrize("shared", [True, False])
def test_only_robots_within_k_hops_influence_robot_i(shared, attention):
    module = make_module(gacm_shared_weights=shared, gacm_rounds=3, gacm_attention=attention)
    obs = chain_obs()

    def outputs(o: Obs) -> torch.Tensor:  # logits and s^l, which feeds the critic too
        with torch.no_grad():
            out = module.forward_train({Columns.OBS: o})
        return torch.cat([out[Columns.ACTION_DIST_INPUTS], out[Columns.EMBEDDINGS]], dim=-1)

    def perturbed(row: int) -> torch.Tensor:
        changed = {k: v.clone() for k, v in obs.items()}
        changed["robots"][0, row] += 3.0
        changed["obstacles"][0, row] -= 2.0
        return outputs(changed)

    reference = outputs(obs)
    # Influence fades with every hop at initialisation: about 2e-3 at 3 hops, 100 times the tolerance.
    assert (perturbed(3) - reference).abs().max() > 10 * ATOL, "robot 3 is 3 hops from robot 0 and must count"
    assert_close(perturbed(4), reference, "robot 4 is 4 hops away (K = 3)")
    assert_close(perturbed(5), reference, "robot 5 is in another graph component")
    assert_close(perturbed(6), reference, "robot 6 is in another graph component")


@pytest.mark.parametrize("attention", ATTENTIONS)
def test_rows_that_robot_mask_marks_zero_have_no_influence(attention):
    module = make_module(fast_forward=False, gacm_attention=attention)
    obs = chain_obs()
    reference = logits(module, obs)
    changed = {k: v.clone() for k, v in obs.items()}
    # Row 7 is padding: give it wild state, obstacles and even edges to robot 0; the mask must win.
    changed["robots"][0, 7] = torch.tensor([1e3, -1e3, float("inf"), float("nan"), 5.0])
    changed["obstacles"][0, 7] = float("nan")
    changed["obstacle_mask"][0, 7] = 1.0
    changed["adjacency"][0, 0, 7] = changed["adjacency"][0, 7, 0] = 1.0
    assert_close(logits(module, changed), reference, "a robot_mask-0 row with garbage and edges")
    # Self edges are not neighbours (eq. (4) sums over j in N_i, no self edge).
    changed = {k: v.clone() for k, v in obs.items()}
    changed["adjacency"][0] += torch.eye(8)
    assert_close(logits(module, changed), reference, "self edges in the adjacency")
    # Likewise a masked obstacle slot of a real row.
    changed = {k: v.clone() for k, v in obs.items()}
    changed["obstacles"][0, 1, 1] = torch.tensor([float("nan"), 9.0, -9.0, 1e4])
    assert_close(logits(module, changed), reference, "an obstacle slot that obstacle_mask marks 0")


def test_isolated_robot_without_obstacles_is_finite_with_finite_gradients():
    module = make_module()
    obs = chain_obs()
    lonely = {k: v.clone() for k, v in obs.items()}
    lonely["adjacency"].zero_()
    lonely["obstacle_mask"].zero_()
    lonely["robot_mask"][0, 1:] = 0.0
    batch = {k: torch.cat([obs[k], lonely[k]]) for k in obs}
    train = module.forward_train({Columns.OBS: batch})
    (train[Columns.ACTION_DIST_INPUTS].sum() + module.compute_values({Columns.OBS: batch}).sum()).backward()
    assert torch.isfinite(train[Columns.ACTION_DIST_INPUTS]).all()
    assert all(torch.isfinite(p.grad).all() for p in module.parameters() if p.grad is not None)


def test_no_obstacle_slots_at_all():
    module = make_module(max_obstacles=0)
    obs = env_batch(n_robots=3, n_obstacles=0, max_obstacles=0)
    assert obs["obstacles"].shape[2] == 0
    assert torch.isfinite(logits(module, obs)).all()


# ---------------------------------------------------------------- the parts against slow references


def test_masked_softmax_matches_softmax_over_the_mask():
    g = torch.Generator().manual_seed(0)
    scores, mask = torch.randn(5, 6, generator=g), torch.rand(5, 6, generator=g) > 0.4
    mask[0] = False
    weights = masked_softmax(scores, mask)
    assert torch.equal(weights[0], torch.zeros(6)), "an all-masked row gives zeros"
    for r in range(1, 5):
        expected = torch.zeros(6)
        expected[mask[r]] = torch.softmax(scores[r, mask[r]], dim=0)
        assert_close(weights[r], expected, f"row {r}")


def test_obstacle_lstm_feeds_the_farthest_first_and_skips_padding():
    torch.manual_seed(0)
    lstm = ObstacleLSTM()
    obstacles = torch.randn(6, 5, 4)
    mask = torch.tensor(
        [[1, 1, 1, 0, 0], [1, 0, 0, 0, 0], [0, 0, 0, 0, 0], [1, 1, 1, 1, 1], [1, 0, 1, 0, 1], [0, 1, 0, 0, 0]]
    ).bool()
    out = lstm(obstacles, mask)
    for r in range(6):
        slots = torch.nonzero(mask[r]).flatten().flip(0)  # nearest first in, so reversed: farthest first
        if len(slots) == 0:
            assert torch.equal(out[r], torch.zeros(10)), "no obstacle: a zero vector"
            continue
        _, (h_n, _) = lstm.lstm(obstacles[r : r + 1, slots])
        assert_close(out[r], h_n[0, 0], f"row {r} against a one-row LSTM over its real obstacles")


@pytest.mark.parametrize("attention", ATTENTIONS)
def test_gacm_readout_of_one_row_equals_the_full_pass(attention):
    torch.manual_seed(0)
    gacm = GACM(hidden_size=16, rounds=3, shared=False, attention=attention, attention_hidden=8)
    h = torch.randn(4, 6, 16)
    adjacency = (torch.rand(4, 6, 6) > 0.5).float()
    adjacency = torch.maximum(adjacency, adjacency.transpose(1, 2))
    robot_mask = torch.ones(4, 6)
    robot_mask[1, 4:] = 0.0
    query = torch.tensor([0, 3, 5, 2])
    full = gacm(h, adjacency, robot_mask)
    assert_close(gacm(h, adjacency, robot_mask, query=query), full[torch.arange(4), query], "query readout")


def test_padding_extent_counts_rows_and_slots_in_use():
    obs = env_batch(n_robots=3, n_obstacles=1)
    real = obs["robot_mask"] > 0.5
    seen = (obs["obstacle_mask"] > 0.5) & real[..., None]
    n, m = padding_extent(real, seen, obs["self_index"].argmax(-1))
    assert n == 3 and m == 1, f"3 robots and 1 obstacle in use, got {(n, m)}"


# ---------------------------------------------------------------- configuration and checkpoints


def test_model_config_keys_are_checked():
    with pytest.raises(ValueError, match="unknown EncircleRLModule model_config keys"):
        module_spec({"gacm_hops": 2})
    with pytest.raises(ValueError, match="gacm_rounds"):
        module_spec({"gacm_rounds": 0})
    with pytest.raises(ValueError, match="gacm_sigma"):
        module_spec({"gacm_sigma": "sigmoid"})
    with pytest.raises(ValueError, match=r"gacm_attention='gatv3' is not one of \('gat', 'gatv2'\)"):
        module_spec({"gacm_attention": "gatv3"})
    with pytest.raises(ValueError, match=r"attention_hidden=0 must be an integer in \[1, 4096\]"):
        module_spec({"attention_hidden": 0})
    # Keys RLlib merges into every model_config are ignored (PPO adds vf_share_layers).
    make_module(vf_share_layers=False, fcnet_hiddens=[256, 256])
    spec = module_spec({"head_hidden": 64})
    assert spec.module_class is EncircleRLModule and spec.model_config["head_hidden"] == 64
    assert spec.model_config["broadcast_hidden"] == 128, "missing keys take the paper's sizes"


@pytest.mark.parametrize("attention", ATTENTIONS)
def test_checkpoint_round_trip(tmp_path, attention):
    module = make_module(gacm_rounds=2, gacm_shared_weights=False, head_hidden=64, gacm_attention=attention)
    obs = env_batch()
    module.save_to_path(tmp_path)
    restored = RLModule.from_checkpoint(tmp_path)
    assert type(restored) is EncircleRLModule, f"expected EncircleRLModule, got {type(restored)}"
    assert restored.encircle_config == module.encircle_config
    assert torch.equal(logits(restored, obs), logits(module, obs)), "restored logits must be identical"
    values = [m.compute_values({Columns.OBS: obs}).detach() for m in (module, restored)]
    assert torch.equal(values[0], values[1])


@pytest.mark.parametrize("attention", ATTENTIONS)
def test_sharing_team_views_is_exact_for_logits_values_and_gradients(attention):
    # n = 8 robots at 16 padding rows: the robots of one step share a view whenever they hear the whole team.
    obs = env_batch(n_robots=8, n_obstacles=3, episodes=4, steps=6, max_robots=16)
    view = torch.cat([obs[k].reshape(len(obs["target"]), -1) for k in OBS_KEYS if k != "self_index"], dim=1)
    first, inverse = team_view_groups(view)
    assert first.numel() < len(view) // 4, "the views of one world step should mostly coincide"
    assert torch.equal(view[first][inverse], view)
    assert torch.equal(first, torch.sort(first).values)  # representatives in batch order
    results = {}
    for share in (True, False):
        module = make_module(max_robots=16, fast_forward=share, gacm_attention=attention)
        out = module.forward_train({Columns.OBS: obs})
        values = module.compute_values({Columns.OBS: obs}, out[Columns.EMBEDDINGS])
        (out[Columns.ACTION_DIST_INPUTS].square().sum() + values.square().sum()).backward()
        grads = torch.cat([p.grad.flatten() for p in module.parameters()])
        results[share] = (out[Columns.ACTION_DIST_INPUTS].detach(), values.detach(), grads)
    for what, a, b in zip(("logits", "values", "gradients"), results[True], results[False], strict=True):
        assert_close(a, b, f"{what}: shared team views vs the paper's pass per observation")


@pytest.mark.parametrize("attention", ATTENTIONS)
def test_packing_real_rows_is_exact_for_logits_values_and_gradients(attention):
    # 6 robots at 12 rows, the padding rows spread among the real ones, so trimming cannot drop them:
    # with packing only the real rows are encoded and updated, and nothing else may change.
    obs = env_batch(n_robots=6, n_obstacles=3, episodes=3, steps=6)
    obs = permute(pad(obs, 12, 4), torch.randperm(12, generator=torch.Generator().manual_seed(2)))
    results, encoded = {}, {}
    for pack in (True, False):
        module = make_module(max_robots=12, fast_forward=pack, gacm_attention=attention)
        sizes: list[int] = []
        module.encoder.register_forward_hook(
            lambda _m, inputs, _out, sizes=sizes: sizes.append(inputs[1].shape[0] * inputs[1].shape[1])
        )  # robot rows encoded: (R, 1, 5) packed, (B, N, 5) in the paper's pass
        out = module.forward_train({Columns.OBS: obs})
        values = module.compute_values({Columns.OBS: obs}, out[Columns.EMBEDDINGS])
        (out[Columns.ACTION_DIST_INPUTS].square().sum() + values.square().sum()).backward()
        grads = torch.cat([p.grad.flatten() for p in module.parameters()])
        results[pack] = (out[Columns.ACTION_DIST_INPUTS].detach(), values.detach(), grads)
        encoded[pack] = sizes[0]
    # Packed: the real rows of the distinct views; the paper's pass: every row of every observation.
    view = torch.cat([obs[k].reshape(len(obs["target"]), -1) for k in OBS_KEYS if k != "self_index"], dim=1)
    first, _ = team_view_groups(view)
    assert encoded[True] == int(obs["robot_mask"][first].sum()) < encoded[False] / 2, encoded
    for what, a, b in zip(("logits", "values", "gradients"), results[True], results[False], strict=True):
        assert_close(a, b, f"{what}: real rows only vs the paper's pass")


def test_large_batches_without_autograd_are_computed_in_exact_chunks(monkeypatch):
    from rllib_encircle.models import encircle_module

    obs = env_batch(n_robots=5, n_obstacles=2, episodes=2, steps=4)
    module = make_module()
    whole = module.compute_values({Columns.OBS: obs}).detach()  # autograd on: one piece
    calls: list[int] = []
    module.encoder.register_forward_hook(lambda _m, inputs, _out: calls.append(inputs[0].shape[0]))
    monkeypatch.setattr(encircle_module, "NO_GRAD_CHUNK", 7)
    with torch.no_grad():
        chunked = module.compute_values({Columns.OBS: obs})
    assert len(calls) == -(-len(obs["target"]) // 7) > 1  # one encoder pass per chunk of 7 observations
    assert_close(chunked, whole, "values in chunks of 7 vs one pass")


@pytest.mark.parametrize("attention", ATTENTIONS)
def test_gacm_on_the_real_rows_alone_equals_the_dense_pass(attention):
    torch.manual_seed(0)
    gacm = GACM(hidden_size=16, rounds=3, attention=attention, attention_hidden=8)
    h = torch.randn(3, 5, 16)
    adjacency = (torch.rand(3, 5, 5) > 0.4).float()
    robot_mask = torch.tensor([[1, 1, 0, 1, 0], [1, 1, 1, 1, 1], [0, 1, 0, 0, 1]]).float()
    full = gacm(h, adjacency, robot_mask).reshape(15, 16)
    rows = robot_mask.flatten().nonzero().squeeze(1)  # (R = 10,) real rows only
    packed = gacm.forward_rows(h.reshape(15, 16)[rows], rows, adjacency, robot_mask)
    assert packed.shape == (10, 16)
    assert_close(packed, full[rows], "every real row")
    read = torch.tensor([1, 6, 9, 14])  # a subset (flat indices): the last round updates only these
    position = torch.searchsorted(rows, read)  # where they are among the computed rows
    got = gacm.forward_rows(h.reshape(15, 16)[rows], rows, adjacency, robot_mask, position)
    assert_close(got, full[read], "read rows")


def test_sharing_respects_partial_views():
    # Robots 0 and 5 of one chain world see different parts of it: their views differ and are not merged.
    a, b = chain_obs(), chain_obs()
    b["self_index"] = torch.zeros_like(b["self_index"])
    b["self_index"][0, 1] = 1.0  # robot 1, same view as robot 0: shared
    c = chain_obs(seed=1)  # another world
    obs = {k: torch.cat([a[k], b[k], c[k], a[k]]) for k in a}
    view = torch.cat([obs[k].reshape(4, -1) for k in OBS_KEYS if k != "self_index"], dim=1)
    first, inverse = team_view_groups(view)
    assert first.tolist() == [0, 2] and inverse.tolist() == [0, 0, 1, 0]
    shared, plain = make_module(fast_forward=True), make_module(fast_forward=False)
    assert_close(logits(shared, obs), logits(plain, obs), "shared vs not, partial views")


def test_relative_obstacles_see_only_the_offset_from_each_robot():
    """obstacles_relative: the LSTM gets p_k - p_j, so moving a robot and its obstacles together leaves the
    obstacle encoding alone; the paper's encoding sees the move."""
    obs = env_batch(n_robots=3, n_obstacles=2)
    shifted = {k: v.clone() for k, v in obs.items()}
    delta = torch.tensor([0.13, -0.07])
    seen = shifted["obstacle_mask"] > 0.5  # (B, N, M)
    shifted["robots"][..., 2:4] += delta * (shifted["robot_mask"][..., None] > 0.5)
    shifted["obstacles"][..., 2:4] += delta * seen[..., None]
    assert seen.any(), "the layouts must hold seen obstacles"
    for relative in (True, False):
        module = make_module(obstacles_relative=relative)
        captured = []
        hook = module.encoder.obstacles.register_forward_hook(
            lambda _m, _i, out, store=captured: store.append(out.detach())
        )
        try:
            logits(module, obs)
            logits(module, shifted)
        finally:
            hook.remove()
        same = torch.allclose(captured[0], captured[1], atol=1e-5)
        assert same == relative, f"obstacles_relative={relative}: encodings equal after the joint move: {same}"


def test_relative_obstacles_is_off_by_default_and_validated():
    assert make_module().encoder.obstacles_relative is False, "the paper's encoding unless asked"
    with pytest.raises(ValueError, match="obstacles_relative must be a bool"):
        make_module(obstacles_relative="yes")


def test_obstacle_position_scale_multiplies_the_lstm_positions_only():
    obs = env_batch(n_robots=3, n_obstacles=2)
    inputs = {}
    for scale in (1.0, 10.0):
        module = make_module(obstacles_relative=True, obstacle_position_scale=scale)
        hook = module.encoder.obstacles.register_forward_pre_hook(
            lambda _m, args, store=inputs, key=scale: store.__setitem__(key, args[0].detach().clone())
        )
        try:
            logits(module, obs)
        finally:
            hook.remove()
    plain, scaled = inputs[1.0], inputs[10.0]  # (R, M, 4)
    assert plain[..., 2:4].abs().max() > 0.1, "real obstacle positions reach the LSTM"
    assert_close(scaled[..., 2:4], 10.0 * plain[..., 2:4], "positions")
    assert_close(scaled[..., 0:2], plain[..., 0:2], "velocities")
    with pytest.raises(ValueError, match=r"obstacle_position_scale=0 is out of range"):
        make_module(obstacle_position_scale=0)


# ---------------------------------------------------------------- the nearby-robot LSTM


def test_nearby_robots_are_the_nearest_heard_relative_to_the_robot_and_scaled():
    own = torch.tensor([[0.1, 0.2, 1.0, 1.0]])
    others = torch.tensor([[[0.0, 0.0, 1.3, 1.0], [0.5, 0.5, 1.0, 1.1], [9.0, 9.0, 1.0, 1.05], [0.0, 0.0, 1.2, 1.0]]])
    heard = torch.tensor([[True, True, False, True]])  # the nearest candidate (index 2) is not heard
    near, mask = nearby_robots(own, others, heard, slots=2, position_scale=10.0)
    assert mask.tolist() == [[True, True]]
    expected = torch.tensor([[[0.4, 0.3, 0.0, 1.0], [-0.1, -0.2, 2.0, 0.0]]])  # index 1 (0.1 m), then 3 (0.2 m)
    assert torch.allclose(near, expected, atol=1e-6), near
    near, mask = nearby_robots(own, others, heard, slots=6)  # more slots than candidates: padded, masked
    assert mask.tolist() == [[True, True, True, False, False, False]]
    assert torch.equal(near[0, 3:], torch.zeros(3, 4))
    assert torch.allclose(near[0, 2], torch.tensor([-0.1, -0.2, 0.3, 0.0]), atol=1e-6)


def test_the_nearby_lstm_sees_the_robots_heard_directly_and_only_their_offsets():
    """s̃^nb (the last ``nearby_hidden`` columns of s^l) changes when a robot robot 0 hears moves, not when one two
    hops off does, nor when the whole team moves together; the paper's module has no such columns."""
    module = make_module(nearby_hidden=16)
    obs = chain_obs()  # robot 0 hears robot 1 only

    def nearby_state(o: Obs) -> torch.Tensor:
        with torch.no_grad():
            return module.forward_train({Columns.OBS: o})[Columns.EMBEDDINGS][:, -16:]

    def moved(rows: slice | int, delta: float) -> Obs:
        changed = {k: v.clone() for k, v in obs.items()}
        changed["robots"][0, rows, 2:4] += delta
        return changed

    reference = nearby_state(obs)
    assert (nearby_state(moved(1, 0.05)) - reference).abs().max() > 10 * ATOL, "robot 1 is heard: it must count"
    assert_close(nearby_state(moved(2, 0.5)), reference, "robot 2 is two hops off")
    assert_close(nearby_state(moved(slice(0, 7), 0.3)), reference, "the whole team moved together")
    assert make_module().nearby is None and make_module().actor.net[0].in_features == 160
    with pytest.raises(ValueError, match=r"nearby_hidden=-1 must be an integer in \[0, 4096\]"):
        make_module(nearby_hidden=-1)


def test_loading_a_module_prints_no_deprecation_warning_of_rllibs_own(caplog: pytest.LogCaptureFixture) -> None:
    """RLlib's RLModule.__init__ builds a deprecated RLModuleConfig for every module; its warning is dropped."""
    import logging

    from rllib_encircle.policies.learned import load_policy

    pretrained = Path(__file__).resolve().parents[1] / "rllib_encircle" / "pretrained" / "table1_paper"
    with caplog.at_level(logging.WARNING):
        load_policy(pretrained)
        deprecation = logging.getLogger("ray._common.deprecation")
        deprecation.warning("`RLModule(config=[RLModuleConfig object])` has been deprecated.")  # as RLlib logs it
        deprecation.warning("another deprecation")  # others still pass
    messages = [r.getMessage() for r in caplog.records]
    assert not [m for m in messages if "RLModule(config=" in m], messages
    assert "another deprecation" in messages


def test_modules_saved_with_the_retired_speed_up_keys_still_load_but_configs_refuse_them() -> None:
    from rllib_encircle.models.config import EncircleModelConfig
    from rllib_encircle.models.encircle_module import model_config_of

    saved = {"trim_padding": True, "share_team_views": False, "pack_robot_rows": True, "vf_share_layers": False}
    assert model_config_of(saved) == EncircleModelConfig(), "keys without weights of their own are ignored"
    with pytest.raises(ValueError, match=r"unknown EncircleRLModule model_config keys: \['trim_padding'\]"):
        EncircleModelConfig.from_dict({"trim_padding": True})  # a config file: the one switch is fast_forward
