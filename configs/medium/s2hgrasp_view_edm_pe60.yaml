# Medium CPU benchmark, View split: the edm head (s2hgrasp_view_edm.yaml) with the penetration
# loss weighted 4× the paper's (λ_pe = 60 instead of 15): does a stronger L_penetr in training
# make the unguided grasps shallower? 3 epochs.
#   python scripts/train.py --config configs/medium/s2hgrasp_view_edm_pe60.yaml
_base_: s2hgrasp_view_edm.yaml
model:
  loss:
    penetration: 60.0
run:
  name: medium_s2hgrasp_view_edm_pe60
