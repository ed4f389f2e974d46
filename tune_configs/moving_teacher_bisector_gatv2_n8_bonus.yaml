# moving_teacher_bisector_gatv2_n8_best.yaml with a reward for the encirclement itself (env.encircle_bonus 5, not
# one of the paper's settings). The paper's reward shrinks smoothly toward the circle and says nothing of the
# 0.05 m tolerances that decide success; at n = 8, v_T = 0.6 PPO raised its mean per-step reward while greedy
# success drifted down (docs/RESULTS.md, "A sharpened policy and plain PPO at n = 8"). Each robot gets the bonus
# on the step its team is encircled, the step the episode terminates. Evaluations and the final test report the
# paper's MPR (without the bonus); `encircle eval` uses no bonus.
# From the shipped kept module:
#   encircle train --config tune_configs/moving_teacher_bisector_gatv2_n8_bonus.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher_bisector_gatv2_n8_best/stage20_n8_m2_v0.6
# Result (docs/RESULTS.md, "A reward for the encirclement"): evaluations 92.0-95.0 (mean 93.28, the same config
# without the bonus 93.38 on the same rounds); its kept module (update 10) 94.875 % on seeds 400-415, the start
# 94.96: no gain.
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
  encircle_bonus: 5.0  # each robot, on the step its team is encircled (the paper: none)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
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
