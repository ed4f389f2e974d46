"""The policy network's parts built from an :class:`~rllib_encircle.models.config.EncircleModelConfig`: the one place
their sizes are wired, for the batched RLlib module and for the robot's pieces (``onboard.robot_policy``) alike."""

from __future__ import annotations

from rllib_encircle.models.config import EncircleModelConfig
from rllib_encircle.models.encoders import TeamEncoder
from rllib_encircle.models.gacm import GACM
from rllib_encircle.models.heads import ActorHead, CriticHead
from rllib_encircle.models.obstacle_lstm import ObstacleLSTM


def build_encoder(
    cfg: EncircleModelConfig, robot_features: int, target_features: int, obstacle_features: int
) -> TeamEncoder:
    """Obstacle LSTM, Encoder, Process and Broadcast FCs for observations with these feature sizes."""
    return TeamEncoder(
        robot_features=robot_features,
        target_features=target_features,
        obstacle_features=obstacle_features,
        target_hidden=cfg.target_hidden,
        obstacle_hidden=cfg.obstacle_hidden,
        process_hidden=cfg.process_hidden,
        broadcast_hidden=cfg.broadcast_hidden,
        activation=cfg.activation,
        obstacles_relative=cfg.obstacles_relative,
        obstacle_position_scale=float(cfg.obstacle_position_scale),
    )


def build_gacm(cfg: EncircleModelConfig) -> GACM:
    """K rounds of graph attention, eq. (4)."""
    return GACM(
        hidden_size=cfg.broadcast_hidden,
        rounds=cfg.gacm_rounds,
        shared=cfg.gacm_shared_weights,
        negative_slope=cfg.attention_slope,
        activation=cfg.activation,
        sigma=cfg.gacm_sigma,
        attention=cfg.gacm_attention,
        attention_hidden=cfg.attention_hidden,
    )


def build_nearby(cfg: EncircleModelConfig) -> ObstacleLSTM | None:
    """The LSTM over the nearby robots (4 features each: relative velocity and position), or None (the paper's)."""
    return ObstacleLSTM(4, cfg.nearby_hidden) if cfg.nearby_hidden else None


def embedding_size(cfg: EncircleModelConfig) -> int:
    """Width of s^l = [s̃^jn ‖ h̃ ‖ s̃^nb] (s̃^nb only with ``nearby_hidden``)."""
    return cfg.process_hidden + cfg.broadcast_hidden + cfg.nearby_hidden


def build_actor(cfg: EncircleModelConfig, n_actions: int) -> ActorHead:
    """The actor on s^l."""
    return ActorHead(embedding_size(cfg), cfg.head_hidden, n_actions, cfg.activation)


def build_critic(cfg: EncircleModelConfig) -> CriticHead:
    """The critic on s^l."""
    return CriticHead(embedding_size(cfg), cfg.head_hidden, cfg.activation)
