# Paper Table I, last stage with a teacher: PPO at n = 8 from the shipped n = 8 module, with the teacher
# term (cross-entropy toward the scripted controller's action, weight 0.5) holding it near the
# controller while PPO tunes it. The stage's threshold is out of reach on purpose: the run trains at
# n = 8 for stop.minutes, then the final test (500 episodes, a new seed) runs on its last checkpoint.
# Without the teacher term the same continuation lost success (docs/RESULTS.md, Table I).
#   encircle train --config tune_configs/stationary_teacher.yaml --start-stage 6 \
#       --restore rllib_encircle/pretrained/imitation/stage06_n8_m2_v0.0
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # anchor to the scripted controller (95.4 % at n = 8)
curriculum:
  threshold: 0.99     # not reached on purpose: train at n = 8 until stop.minutes
  consecutive: 2       # two evaluations in a row at >= the threshold
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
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
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 48700000  # the paper's whole budget; our goal is a tenth of it
  minutes: 25         # then the final test of the last checkpoint
