# Paper Table III, improved: PPO continues a module cloned from the scripted controller at v_T = 0.4
# (encircle imitate), under the paper's greedy rule; otherwise as stationary_imitation.yaml (rehearsal 0.4,
# lr 1e-4, two passing evaluations in a row). Then the paper's test grid, n = 3 ... 7, m = 2, 3, 4:
#   encircle imitate --out runs/imitation/escape04_n2-5 --robots 2-5 --target-speed 0.4 --episodes 400 --rounds 3 --epochs 3
#   encircle train --config tune_configs/generalization_imitation.yaml --restore runs/imitation/escape04_n2-5
#   python tools/generalization_table.py RUN_DIR/trial_*/stages/stage03_n5_m2_v0.4 --paper
env:
  n_obstacles: 2
  target_speed: 0.4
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
evaluation:
  interval: 5
  episodes: 100
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 20000000
  minutes: null
