# PCN + DG (the paper's Table 3): DiffuGrasp (without Global Perception) trained on the
# completed cloud of a frozen PCN, Object-S2HGD loss weights (from s2hgrasp_object.yaml).
# Train configs/pcn_object.yaml first.
_base_: s2hgrasp_object.yaml
arch: pcn_dg
init_from: runs/pcn_object/ckpt_last.pt
model:
  use_global_perception: false
run:
  name: pcn_dg_object
