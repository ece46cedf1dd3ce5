# Medium CPU benchmark, Object split: s2hgrasp_object_pe60.yaml (x0 head, λ_param 250, λ_pe 60,
# 2 epochs) with the contact-map loss weighted 3× the paper's (λ_cmap 900 instead of 300): does a
# stronger pull toward the annotated grasp's contacts keep on the object the hands that the
# stronger penetration loss moves out of it?
#   python scripts/train.py --config configs/medium/s2hgrasp_object_pe60_cmap900.yaml
_base_: s2hgrasp_object_pe60.yaml
model:
  loss:
    cmap: 900.0
run:
  name: medium_s2hgrasp_object_pe60_cmap900
