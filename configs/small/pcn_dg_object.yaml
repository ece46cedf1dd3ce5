# Small CPU benchmark, Object split: PCN + DG (the paper's Table 3). DiffuGrasp without Global
# Perception on the completed cloud of the frozen PCN of pcn_object.yaml; train that first.
_base_: s2hgrasp_object.yaml
arch: pcn_dg
init_from: runs/small_pcn_object/ckpt_last.pt
model:
  use_global_perception: false
run:
  name: small_pcn_dg_object
