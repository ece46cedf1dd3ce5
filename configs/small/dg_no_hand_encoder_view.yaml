# Small CPU benchmark, View split: S2HGrasp without the hand encoder (the noised parameters are
# decoded directly as one token, the SceneDiffuser way): the paper's Table 2 "w/o encoder".
_base_: ../small_cpu.yaml
model:
  use_hand_encoder: false
run:
  name: small_dg_no_hand_encoder_view
