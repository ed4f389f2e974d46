# Paper Table I with one change: a fifth, no-op action (paper.md: "Option: a fifth no-op action").
# Greedy evaluation (the paper's) of a 4-action policy cannot hold a slot: at n = 3 the faithful run's policy
# reached 91 % success with sampled actions but 75 % greedy on the same 300 episodes.
# Otherwise as stationary.yaml: m = 2 obstacles, n = 2 ... 8 robots, a stage passes at 90% greedy success.
#   encircle train --config tune_configs/stationary_noop.yaml
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
  noop_action: true    # the improvement: a robot can hold its slot under greedy action selection
curriculum:
  threshold: 0.9
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
    - {n_robots: 4}
    - {n_robots: 5}
    - {n_robots: 6}
    - {n_robots: 7}
    - {n_robots: 8}
evaluation:
  interval: 5
  episodes: 100
  final_episodes: 500
stop:
  env_steps: 48700000  # the paper's whole budget; our goal is a tenth of it
  minutes: null
