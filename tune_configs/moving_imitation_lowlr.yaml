# Paper Table II, improved: moving_imitation.yaml with lr 3e-5 instead of 1e-4. At 1e-4, PPO lowered the
# clone's greedy success at v_T = 0.2 with n = 6 (first run) and n = 7 (second run) from about 95 % to 62-75 %
# (docs/RESULTS.md). Used from stage 5 on, from a module cloned at n = 6 ... 8:
#   encircle imitate --init MODULE --out runs/imitation/moving_n6-8_herd03 --robots 6-8 \
#       --target-speed 0.2,0.4,0.6 --episodes 150 --rounds 3 --epochs 3
#   encircle train --config tune_configs/moving_imitation_lowlr.yaml --restore runs/imitation/moving_n6-8_herd03 \
#       --start-stage 5
env:
  n_obstacles: 2
  frame: target
ppo:
  lr: 0.00003          # a third of moving_imitation.yaml's: PPO at 1e-4 lowered the clone at n = 6, 7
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
