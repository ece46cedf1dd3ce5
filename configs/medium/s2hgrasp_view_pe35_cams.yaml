# Medium CPU benchmark, View split: the x0 head of s2hgrasp_view.yaml (the default model's head)
# on the medium_cams build (cameras at random distances and elevations, as users hold them) with
# the penetration loss weighted as in s2hgrasp_object_pe35.yaml (lambda_pe = 35; the paper: 15); 3 epochs.
#   python scripts/train.py --config configs/medium/s2hgrasp_view_pe35_cams.yaml run.num_threads=2
_base_: s2hgrasp_view.yaml
data:
  root: data/built/medium_cams
model:
  loss:
    penetration: 35.0
schedule:
  epochs: 3
run:
  name: medium_s2hgrasp_view_pe35_cams
