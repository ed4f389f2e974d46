# Paper Table II, improved: moving_teacher.yaml with a faster teacher. The policy tracks its teacher from
# a few points below, so a better teacher should lift it. At v_T = 0.6, n = 5 the controller with
# approach_rate 8 succeeds 96.3 % against 91.0 % with the baseline's 5 (encircle eval --robots 5
# --obstacles 2 --target-speed 0.6 --episodes 300 --scripted-param approach_rate=8), where
# moving_teacher.yaml stalled at 84-93 % (docs/RESULTS.md). Used from stage 17, from run f's stage-16 module:
#   encircle train --config tune_configs/moving_teacher_fast.yaml \
#       --restore runs/moving_teacher_f/trial_936f7_00000/stages/stage16_n4_m2_v0.6 --start-stage 17
env:
  n_obstacles: 2
  frame: target
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller's action
  teacher_params:
    approach_rate: 8.0 # the teacher closes on its slot faster (ScriptedParams; the baseline's is 5)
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
