# moving_teacher_bisector_gatv2_n8.yaml from a sharpened module, with plain PPO: can PPO's own reward lift
# n = 8 at v_T = 0.6 once its sampled episodes mostly succeed? The n = 8 module of the stage-0 run encircles in
# 88.6 % of greedy episodes but 5.6 % of sampled ones; `encircle sharpen` multiplies its logits by 4, which
# keeps every greedy action and lifts the sampled rate to 73.8 %. Here there is no teacher term and no entropy
# bonus (either pulls the policy soft again: with the n8 file's teacher term at temperature 0.3 / 4 and the
# bonus, the sampled rate fell from 77 to 26 % in 18 updates and the entropy rose from 0.59 to 0.98).
#   encircle sharpen rllib_encircle/pretrained/moving_teacher_bisector_gatv2_s0/stage20_n8_m2_v0.6 \
#       --out runs/sharp/s20_x4 --factor 4
#   encircle train --config tune_configs/moving_teacher_bisector_gatv2_n8_sharp.yaml --restore runs/sharp/s20_x4
# Result (docs/RESULTS.md, "A sharpened policy and plain PPO at n = 8"): sampled training episodes at n = 8
# succeeded 60-87 % for all 60 updates and the entropy stayed at 0.47-0.60, but the greedy evaluations fell
# (86, 88, 91, 86, 84, 84, 87, 75, 78, 84, 84, 86) and the final test is 85.0 % (from 90.6): no gain.
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  entropy_coeff: 0.0   # no pull back toward a soft policy
  teacher_coeff: 0.0   # plain PPO: only the reward
curriculum:
  threshold: 0.9
  consecutive: 1000    # no pass: the stage trains its whole budget
  max_updates: 60      # then the stage ends (not a pass) and the final test runs
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  start_stage: 20      # n = 8, v_T = 0.6 only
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
