# Paper Table II, improved: moving_teacher_fine.yaml with a sharper policy for the large teams at v_T = 0.6.
# In moving_teacher_fine.yaml's run the greedy policy passed n = 5 at v_T = 0.6 but its sampled training
# episodes at n >= 6 succeeded under 10 %: the soft teacher term (T = 0.3) and the entropy bonus keep
# probability on near-tie actions, and one robot's sampled slip fails a team of eight, so PPO's own signal
# is nearly all failures. Here the teacher's target is sharper (T = 0.1) and there is no entropy bonus.
# Measured (docs/RESULTS.md, "A sharper policy"): sampled success at n = 6 went from 10.4 to 23.0 %, but
# the greedy policy did not rise (n = 6 / 7 / 8: 87.0 / 75.8 / 34.2 % against 90.6 / 75.8 / 45.2 %).
# Run from stage 18 with --restore of that run's stage-17 module, the module its own stage 18 started from:
#   encircle train --config tune_configs/moving_teacher_fine_sharp.yaml \
#       --restore rllib_encircle/pretrained/moving_teacher_fine/stage17_n5_m2_v0.6 --start-stage 18
env:
  n_obstacles: 2
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  entropy_coeff: 0.0   # no bonus for spreading the policy (moving_teacher_fine.yaml: 0.01, the default)
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller
  teacher_temperature: 0.1  # sharper target than moving_teacher_fine.yaml's 0.3: near-ties within ~0.1 stay soft
  teacher_rows: 4096   # label 4096 random robot steps per update: planning over 9 actions is ~14x slower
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
