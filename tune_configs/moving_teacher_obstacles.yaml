# Paper Table II, improved: moving_teacher.yaml with the rows that avoid obstacles weighted 10x in the
# teacher term (ppo.teacher_obstacle_weight). Modules trained with uniform weights collided with obstacles
# on the way to the circle as often as with the obstacles hidden from them (39 % of episodes at n = 2,
# v_T = 0.4; the controller: 1 %), and agreed with the controller no more than chance on the 5-7 % of
# robot observations where the obstacles change its action (docs/RESULTS.md). Used from stage 7, from the
# shipped stage-6 module:
#   encircle train --config tune_configs/moving_teacher_obstacles.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher/stage06_n8_m2_v0.2 --start-stage 7
env:
  n_obstacles: 2
  frame: target
ppo:
  lr: 0.0001                    # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5            # weight of the cross-entropy toward the scripted controller's action
  teacher_obstacle_weight: 10.0 # rows where the obstacles change the controller's action weigh 10x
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
