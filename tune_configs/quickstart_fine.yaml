# The quick start with four short pushes (env.fine_actions): a robot at rest can move 0.05 m, so a
# greedy team can park on its slots instead of on the 0.2 m lattice that full pushes leave it on; the
# quick start's greedy n = 3 failures are robots parked a few centimetres off (docs/RESULTS.md).
#   encircle train --config tune_configs/quickstart_fine.yaml
# The same as quickstart.yaml but for env.fine_actions. Three runs passed, n = 3 after 80, 105 and 125
# updates (140-195 in all, 12-21 minutes; tests 89.4, 86.8, 94.0 %); docs/RESULTS.md, "Short pushes".
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target        # positions relative to the target (the paper's "world" frame is an option)
  noop_action: true    # a fifth, no-op action: greedy robots can hold their slot (docs/RESULTS.md)
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
curriculum:
  threshold: 0.9       # greedy success over 100 episodes that passes a stage (the paper's 90%)
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 % (n = 3 starts at 0-4 % for 20-80 updates)
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
evaluation:
  interval: 5          # evaluate every 5 updates
  episodes: 100
  final_episodes: 500  # the final test: 500 greedy episodes, a seed no evaluation used
stop:
  env_steps: 3000000
  minutes: 90
