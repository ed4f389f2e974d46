# Shared by the best routes of Tables II and III (tune_configs/table2_best.yaml, table3_best.yaml): nine
# actions, GATv2 attention, and PPO with the count-free scripted controller as a soft teacher term.
env:
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
ppo:
  lr: 0.0001           # fine-tuning a module that already acts: small steps
  teacher_coeff: 0.5   # weight of the cross-entropy toward the scripted controller
  teacher_temperature: 0.3  # soft target: softmax(-(c - min c) / 0.3) over its plan costs of the 9 actions
  teacher_rows: 4096   # label 4096 random robot steps per update (planning over 9 actions is slow)
  teacher_params:
    slot_rule: bisector  # each robot heads for the bisector of its two bearing-neighbours: no team count
curriculum:
  consecutive: 2       # two evaluations in a row at >= 90 %: no lucky pass
  plateau_patience: 4  # 4 evaluations (20 updates) without a new best: a fifth of the learning rate ...
  plateau_floor: 0.5   # ... counted once the stage's best is 50 %
  rehearsal: 0.4       # probability that a training episode takes an earlier stage's task
