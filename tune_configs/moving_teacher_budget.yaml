# Paper Table II to its end in bounded time: moving_teacher_fast.yaml with an update budget per stage.
# The stages n = 5 ... 8 at v_T = 0.6 have not passed 90 % with any setting tried (docs/RESULTS.md: the
# student tracks its teacher ~5-10 points below, and the controller is under 90 % at n = 6 ... 8). With
# curriculum.max_updates a stage that has not passed after 20 updates ends anyway (its module is saved, marked
# not passed), so the run reaches n = 8 at v_T = 0.6 and ends with the paper's Table II final test there.
# Used from stage 17, from the shipped stage-16 module:
#   encircle train --config tune_configs/moving_teacher_budget.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher/stage16_n4_m2_v0.6 --start-stage 17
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
  max_updates: 20      # an unpassed stage ends after 20 updates and the run goes on (not a pass)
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
