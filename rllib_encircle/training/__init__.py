"""PPO training under Ray Tune: the typed config, the RLlib pieces (PPO config, curriculum, callbacks,
learner) and the recipe runner behind ``encircle train``.

- :mod:`~.config`: ``TrainConfig`` (plain Python; validating one imports neither torch nor Ray).
- :mod:`~.recipe`: recipe files (``tune_configs/*.yaml``: ``extends``, ``phases``, ``--set`` overrides).
- :mod:`~.ppo_config`: the one ``PPOConfig`` built from a ``TrainConfig``.
- :mod:`~.curriculum`, :mod:`~.plateau`, :mod:`~.rehearsal`, :mod:`~.callbacks`, :mod:`~.recording`,
  :mod:`~.learner`, :mod:`~.algorithm`: what RLlib runs.
- :mod:`~.tune_run`: one phase under ``tune.Tuner`` (run, resume, final test); :mod:`~.recipe_run`: a
  whole recipe, phase after phase.
"""
