# Paper Table II, improved: moving_teacher_fast.yaml with a soft teacher term. The term's target is
# softmax(-(c - min c) / 0.3) over the controller's plan cost c of each first action, not its action: about
# half of a clone's disagreements with the controller are near-ties, where either action costs the plan
# about the same (docs/RESULTS.md, "How closely can the module copy the controller?"). On the same
# controller episodes, clones fitted to these soft labels succeed more often than clones fitted to the
# actions (tools/clone_fidelity.py --shape soft0.3:label_temperature=0.3). At T = 1 the sampled policy
# spread so much that its training episodes fell from 59 to 8-13 % success within 2 updates. Result (run k,
# docs/RESULTS.md): at T = 0.3 no gain over moving_teacher_fast.yaml at stage 17 (evaluations mean 85.6 %
# against 85.5 %, final test 83.6 %). Kept to reproduce that. Used from stage 17:
#   encircle train --config tune_configs/moving_teacher_soft.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher/stage16_n4_m2_v0.6 --start-stage 17
env:
  n_obstacles: 2
  frame: target
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller's action
  teacher_params:
    approach_rate: 8.0 # the teacher closes on its slot faster (ScriptedParams; the baseline's is 5)
  teacher_temperature: 0.3  # soft target over the controller's plan costs (0: its action)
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
