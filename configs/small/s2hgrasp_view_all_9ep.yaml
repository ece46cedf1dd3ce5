# Small CPU benchmark, View split: the default model's recipe (s2hgrasp_view_all.yaml: every
# table-clear grasp of a scene) trained three times as long (9 epochs, the learning-rate drop
# at epoch 6 instead of 2), validated every epoch for the curve: does a longer schedule make the
# x0 head's hands deeper, as the medium-trained ones are?
#   python scripts/train.py --config configs/small/s2hgrasp_view_all_9ep.yaml run.num_threads=2
_base_: s2hgrasp_view_all.yaml
schedule:
  epochs: 9
  milestones: [6]
run:
  name: small_s2hgrasp_view_all_9ep
  val_every_epochs: 1
