# Paper Table II, improved: moving_imitation.yaml plus the teacher term. Every update also pulls the policy
# toward the scripted controller's action on the robot observations it sampled (ppo.teacher_coeff:
# cross-entropy, DAgger inside PPO), so PPO cannot drift far from what the controller knows. Plain PPO
# lowered good clones at v_T = 0.2, n = 7 and 8 at lr 1e-4 and 3e-5 (docs/RESULTS.md). Used from stage 6,
# from the shipped stage-5 module:
#   encircle train --config tune_configs/moving_teacher.yaml \
#       --restore rllib_encircle/pretrained/moving_imitation/stage05_n7_m2_v0.2 --start-stage 6
env:
  n_obstacles: 2
  frame: target
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller's action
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
