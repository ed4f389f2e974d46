"""Reports behind ``encircle results``, ``encircle plot`` and ``encircle eval --report``.

- :mod:`~.paper`: the paper's published figures (Tables I, II and III);
- :mod:`~.run_log`, :mod:`~.run_tables`, :mod:`~.plots`: a training run's ``result.json`` read, tabled beside
  the paper's and drawn; they read files only (no Ray, nothing of ``rllib_encircle.training``);
- :mod:`~.grid`: one policy evaluated on a grid of tasks (the paper's Table II or III);
- :mod:`~.failures`, :mod:`~.obstacles`: how a policy fails, and whether it steers around obstacles.
"""
