# Medium CPU benchmark, View split: Ours at the small_cpu sizes on `medium`
# (configs/data/medium.yaml: 24 categories x 10 objects), trained on every table-clear grasp of
# each scene (a fresh draw per epoch), a warm-up + cosine learning rate sized in steps, and a
# validation every 500 steps for the curve in the README. The base of the other medium View
# configs (the default model in s2hgrasp/pretrained/ is the small benchmark's).
#   python scripts/train.py --config configs/medium/s2hgrasp_view.yaml
_base_: ../small_cpu.yaml
data:
  root: data/built/medium_table
  grasps: all
schedule:
  epochs: 5  # 1278 steps of 16 per epoch at ~1.5 steps/s on one core: ~75 min
  milestones: []
run:
  name: medium_s2hgrasp_view
  lr_schedule: warmup_cosine
  warmup_steps: 200
  val_every_epochs: 1
  val_every_steps: 500
