# Paper Table I, improved: PPO continues a module cloned from the scripted controller (encircle imitate),
# under the paper's greedy rule; otherwise stationary_greedy_lowlr.yaml (rehearsal 0.4, lr 1e-4, two
# passing evaluations in a row). From the first stage:
#   encircle imitate --out runs/imitation/scripted_n2-8 --episodes 300 --rounds 3 --epochs 3   (26 min)
#   encircle train --config tune_configs/stationary_imitation.yaml --restore runs/imitation/scripted_n2-8
env:
  n_obstacles: 2
  target_speed: 0.0
  frame: target
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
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
  minutes: null
