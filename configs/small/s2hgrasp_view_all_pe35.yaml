# Small CPU benchmark, View split: the default model's recipe (s2hgrasp_view_all.yaml: every
# table-clear grasp of a scene, 3 epochs) with the penetration loss weighted as in
# configs/medium/s2hgrasp_object_pe35.yaml (lambda_pe = 35 instead of the paper's 15).
#   python scripts/train.py --config configs/small/s2hgrasp_view_all_pe35.yaml run.num_threads=2
_base_: s2hgrasp_view_all.yaml
model:
  loss:
    penetration: 35.0
run:
  name: small_s2hgrasp_view_all_pe35
