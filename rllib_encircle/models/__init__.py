"""The policy network (paper Sec. III-D): sizes, obstacle LSTM, encoders, GACM, heads, and the RLlib module.

- :mod:`~rllib_encircle.models.config`: ``EncircleModelConfig``, the ``model_config`` keys (plain Python).
- :mod:`~rllib_encircle.models.obstacle_lstm`, :mod:`~.encoders`, :mod:`~.gacm`, :mod:`~.heads`: plain
  ``nn.Module`` parts (torch only); :mod:`~.parts` builds them from a config (the module and the robot runtime).
- :mod:`~rllib_encircle.models.encircle_module`: ``EncircleRLModule``, which composes them for RLlib, and
  ``module_spec()`` for ``PPOConfig.rl_module(rl_module_spec=...)`` (imports Ray).

Import from the submodules; this package imports nothing, so validating a config loads neither torch nor Ray.
"""
