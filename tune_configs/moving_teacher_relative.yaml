# Paper Table II, improved: moving_teacher_obstacles.yaml (avoidance rows 10x in the teacher term) with
# the obstacle LSTM fed obstacle positions relative to each robot, in decimetres (model options
# obstacles_relative, obstacle_position_scale). Modules with the paper's encoding were obstacle-blind:
# they collided with obstacles as often with the obstacles hidden from them (docs/RESULTS.md,
# tools/obstacle_avoidance.py). Run from a fresh clone with the same options:
#   encircle imitate --out runs/imitation/ab_relative_x10 --robots 2-4 --target-speed 0.4 --episodes 200 \
#       --rounds 5 --epochs 4 --obstacles-relative --obstacle-scale 10
#   encircle train --config tune_configs/moving_teacher_relative.yaml --restore runs/imitation/ab_relative_x10
env:
  n_obstacles: 2
  frame: target
model:
  obstacles_relative: true      # the LSTM sees p_k - p_j; the observation stays the paper's
  obstacle_position_scale: 10.0 # ... in decimetres
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller's action
  teacher_obstacle_weight: 10.0  # rows where the obstacles change the controller's action weigh 10x
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  stages:
    - {target_speed: 0.2, n_robots: 2}
    - {target_speed: 0.2, n_robots: 3}
    - {target_speed: 0.2, n_robots: 4}
    - {target_speed: 0.2, n_robots: 5}
    - {target_speed: 0.2, n_robots: 6}
    - {target_speed: 0.2, n_robots: 7}
    - {target_speed: 0.2, n_robots: 8}
    - {target_speed: 0.4, n_robots: 2}
    - {target_speed: 0.4, n_robots: 3}
    - {target_speed: 0.4, n_robots: 4}
    - {target_speed: 0.4, n_robots: 5}
    - {target_speed: 0.4, n_robots: 6}
    - {target_speed: 0.4, n_robots: 7}
    - {target_speed: 0.4, n_robots: 8}
    - {target_speed: 0.6, n_robots: 2}
    - {target_speed: 0.6, n_robots: 3}
    - {target_speed: 0.6, n_robots: 4}
    - {target_speed: 0.6, n_robots: 5}
    - {target_speed: 0.6, n_robots: 6}
    - {target_speed: 0.6, n_robots: 7}
    - {target_speed: 0.6, n_robots: 8}
evaluation:
  interval: 5
  episodes: 100
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 56900000  # the paper's budget (13,900 x 4,096)
  minutes: null
