# Medium CPU benchmark, Object split: s2hgrasp_object.yaml (x0 head, λ_param 250, 2 epochs) with
# the penetration loss of s2hgrasp_view_edm_pe60.yaml (λ_pe = 60 instead of 20).
#   python scripts/train.py --config configs/medium/s2hgrasp_object_pe60.yaml
_base_: s2hgrasp_object.yaml
model:
  loss:
    penetration: 60.0
run:
  name: medium_s2hgrasp_object_pe60
