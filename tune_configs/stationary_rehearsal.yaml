# Paper Table I as stationary_sampled.yaml (sampled actions in the curriculum's evaluation), plus rehearsal:
# 40 % of the training episodes replay the team size of an earlier stage (uniformly among them), so that
# the policy does not forget them. Why: trained stage by stage only, our n = 5 policy succeeded 4.4 % at
# n = 3, where its n = 3 ancestor succeeded 98.6 % (docs/RESULTS.md, "Generalization"); the paper's n = 5
# policy stays at 89-99.8 % over n = 3 ... 6. The curriculum still evaluates the current stage only.
#   encircle train --config tune_configs/stationary_rehearsal.yaml
# Continue from a module that passed the first stages (stage 3 is n = 5):
#   encircle train --config tune_configs/stationary_rehearsal.yaml --restore MODULE_OR_CHECKPOINT --start-stage 3
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
curriculum:
  threshold: 0.9
  rehearsal: 0.4       # the change: probability that a training episode takes an earlier stage's task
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
  explore: true        # as stationary_sampled.yaml: sampled actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 48700000  # the paper's whole budget; our goal is a tenth of it
  minutes: null
