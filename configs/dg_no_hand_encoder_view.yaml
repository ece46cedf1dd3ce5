# S2HGrasp without the hand encoder: the noised parameters are decoded directly as one token
# (the SceneDiffuser way) on View-S2HGD: the paper's Table 2 "w/o encoder" row. Global
# Perception stays on and starts from the same GSP pre-training as s2hgrasp_view.yaml.
_base_: s2hgrasp_view.yaml
model:
  use_hand_encoder: false
run:
  name: dg_no_hand_encoder_view
