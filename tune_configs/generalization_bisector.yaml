# Table III with a count-free teacher: generalization_fine.yaml, but the scripted controller that labels the
# clone and the teacher term picks its slot with the bisector rule (scripted slot_rule: bisector): each robot
# heads for the bisector of its two bearing-neighbours, the same rule at every team size, where the default
# rule gives rank k of n the slot 2 pi k / n and so needs the count. The question: does a student of a
# count-free teacher carry to the team sizes it never sees (n = 6, 7)? The protocol is the paper's: the
# clone, PPO and the teacher see n = 2 ... 5 only.
#   encircle imitate --out runs/imitation/escape04_bisector_n2-5 --robots 2-5 --target-speed 0.4 \
#       --actions fine --episodes 300 --rounds 3 --epochs 4 --label-temperature 0.3 \
#       --scripted-param slot_rule=bisector
#   encircle train --config tune_configs/generalization_bisector.yaml --restore runs/imitation/escape04_bisector_n2-5
#   python tools/generalization_table.py RUN_DIR/trial_*/stages/stage03_n5_m2_v0.4 --paper
# Result: every stage passed at 10 updates (40 updates, 165k env steps, 9.3 min); the n = 5 module 99.4 % on
# 500 episodes (pretrained/generalization_bisector/), final test 99.4 %; n = 6 / 7 at m = 2: 93.6 / 41.0 %
# (the even-slot teacher of generalization_fine.yaml: 58.2 / 32.4 %; the paper: 96.0 / 83.8 %).
env:
  n_obstacles: 2
  target_speed: 0.4
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller
  teacher_temperature: 0.3  # soft target: softmax(-(c - min c) / 0.3) over its plan costs of the 9 actions
  teacher_rows: 4096   # label 4096 random robot steps per update: planning over 9 actions is ~14x slower
  teacher_params:
    slot_rule: bisector  # the count-free slot rule (its herding and obstacle-clear phases do not apply)
curriculum:
  threshold: 0.9
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  max_updates: 40      # an unpassed stage ends after 40 updates and the run goes on (not a pass)
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
  stages:
    - {n_robots: 2}
    - {n_robots: 3}
    - {n_robots: 4}
    - {n_robots: 5}
evaluation:
  interval: 5
  episodes: 100
  explore: false       # the paper's rule: greedy actions in the curriculum's evaluation
  final_episodes: 500
stop:
  env_steps: 20000000
  minutes: null
