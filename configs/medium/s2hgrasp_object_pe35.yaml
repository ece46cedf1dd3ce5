# Medium CPU benchmark, Object split: s2hgrasp_object.yaml (x0 head, λ_param 250, 2 epochs) with
# the penetration loss between that config's and s2hgrasp_object_pe60.yaml's (λ_pe = 35, about
# their geometric mean): a third point on the volume/displacement curve of the two runs.
#   python scripts/train.py --config configs/medium/s2hgrasp_object_pe35.yaml
_base_: s2hgrasp_object.yaml
model:
  loss:
    penetration: 35.0
run:
  name: medium_s2hgrasp_object_pe35
