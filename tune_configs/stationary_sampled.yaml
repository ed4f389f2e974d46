# Paper Table I with one change: the curriculum's evaluation samples actions from the policy, as it acts in
# training, instead of taking the argmax (the paper's greedy rule).
# Why: with the paper's 4 actions a robot cannot stay put, and under argmax a robot at its slot overshoots. At
# n = 3 the faithful run's policy reached 91 % success sampled and 75 % greedy on the same 300 episodes, and
# its greedy evaluation never passed 90 %. The fifth, no-op action (stationary_noop.yaml) fixes greedy
# evaluation, but at n = 4 those robots come to rest off their slots and the stage does not pass.
# The final test reports both: sampled (this file's rule) and greedy (the paper's), on the same episodes.
# Otherwise as stationary.yaml: m = 2 obstacles, n = 2 ... 8 robots, a stage passes at 90 % success.
#   encircle train --config tune_configs/stationary_sampled.yaml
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
  explore: true        # the change: sampled actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 48700000  # the paper's whole budget; our goal is a tenth of it
  minutes: null
