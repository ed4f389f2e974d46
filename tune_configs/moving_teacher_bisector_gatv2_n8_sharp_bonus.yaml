# moving_teacher_bisector_gatv2_n8_bonus.yaml with robots that sample near their greedy action
# (model.sample_temperature 0.25: softmax(logits / 0.25), in exploration and in PPO's loss). At n = 8, v_T = 0.6
# the module's own sampled episodes succeed 5-13 % while its greedy ones succeed ~94 %, so PPO learned from
# episodes unlike the ones that count, and the encirclement bonus was paid in few of them. At temperature 0.25
# most sampled episodes succeed (a sharpened module: 73.8 %, docs/RESULTS.md). The teacher term still fits the
# actor's own logits at the controller's soft labels (temperature 0.3), which keeps them from collapsing; the
# greedy action, which the evaluations use, does not depend on the temperature.
# From the shipped kept module:
#   encircle train --config tune_configs/moving_teacher_bisector_gatv2_n8_sharp_bonus.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher_bisector_gatv2_n8_best/stage20_n8_m2_v0.6
# Result (docs/RESULTS.md, "A reward for the encirclement"): sampled training episodes succeed 87.6 % (9.4 at
# temperature 1), yet the greedy evaluations stay where they were (mean 93.74); its module 94.20 % on seeds
# 400-415, the start 94.96: no gain.
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
  encircle_bonus: 5.0  # each robot, on the step its team is encircled (the paper: none)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
  sample_temperature: 0.25  # sample from softmax(logits / 0.25): near the greedy action (the paper: 1)
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 2.0   # four times moving_teacher_bisector_gatv2.yaml's 0.5
  teacher_temperature: 0.3  # soft target: softmax(-(c - min c) / 0.3) over its plan costs of the 9 actions
  teacher_rows: 4096   # label 4096 random robot steps per update: planning over 9 actions is ~14x slower
  teacher_params:
    slot_rule: bisector  # the count-free slot rule (its herding and obstacle-clear phases do not apply)
    obstacle_weight: 0.2  # a 25th of the default 5: at n = 8, v_T = 0.6 it encircles 98.25 % instead of 94.25
curriculum:
  threshold: 0.9
  consecutive: 1000    # no pass: the stage trains its whole budget
  max_updates: 60      # then the stage ends (not a pass) and the final test runs
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  start_stage: 20      # n = 8, v_T = 0.6 only
  keep_best: true      # also keep the best-evaluated module in stages/best/, and test it beside the last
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
  episodes: 1000       # standard error ~0.75 points at 94 %: evaluations that can tell modules apart
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 56900000  # the paper's budget (13,900 x 4,096)
  minutes: null
