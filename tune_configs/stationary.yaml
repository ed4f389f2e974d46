# Paper Table I: stationary target, m = 2 obstacles, n = 2 ... 8 robots, a stage passes at 90%
# greedy evaluation success. The paper used 11,900 updates of 4,096 env steps (48.7 M env steps).
#   encircle train --config tune_configs/stationary.yaml
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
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
