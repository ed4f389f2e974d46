# Table III with the count-free teacher and dynamic attention: generalization_bisector.yaml with GACM's
# attention logits aᵀ LeakyReLU(U E^i + V E^j) (GATv2) instead of the paper's LeakyReLU(aᵀ[E^i ‖ E^j]). The
# paper's logits are static: every robot ranks the others alike (tests/test_model.py), so none can attend
# to its own two bearing-neighbours, which the bisector rule is about. At n = 7 the paper-attention student
# fails by stalling on the circle with uneven gaps (20-86 degrees where 51 are even; best spacing error over
# an episode 0.057 m, median of the failures, against the 0.05 tolerance). The protocol is the paper's:
# the clone, PPO and the teacher see n = 2 ... 5 only.
#   encircle imitate --out runs/imitation/escape04_bisector_gatv2_n2-5 --robots 2-5 --target-speed 0.4 \
#       --actions fine --episodes 300 --rounds 3 --epochs 4 --label-temperature 0.3 \
#       --scripted-param slot_rule=bisector --model gacm_attention=gatv2
#   encircle train --config tune_configs/generalization_bisector_gatv2.yaml \
#       --restore runs/imitation/escape04_bisector_gatv2_n2-5
#   python tools/generalization_table.py RUN_DIR/trial_*/stages/stage03_n5_m2_v0.4 --paper
env:
  n_obstacles: 2
  target_speed: 0.4
  frame: target
  noop_action: true    # action 4: no push
  fine_actions: true   # actions 5-8: +x, -x, +y, -y at a quarter of the force (0.05 m from rest)
model:
  gacm_attention: gatv2  # dynamic attention: a robot can weigh its own bearing-neighbours above the rest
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
