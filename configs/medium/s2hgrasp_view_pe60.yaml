# Medium CPU benchmark, View split: the x0 head of s2hgrasp_view.yaml on the paper's camera rings
# (medium_table) with the penetration loss weighted 4x the paper's (lambda_pe = 60 instead of 15),
# 3 epochs: s2hgrasp_view_pe60_cams.yaml on the rings, to tell the cameras' effect on depth from
# the loss weight's.
#   python scripts/train.py --config configs/medium/s2hgrasp_view_pe60.yaml run.num_threads=2
_base_: s2hgrasp_view.yaml
model:
  loss:
    penetration: 60.0
schedule:
  epochs: 3
run:
  name: medium_s2hgrasp_view_pe60
