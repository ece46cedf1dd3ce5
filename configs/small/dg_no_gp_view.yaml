# Small CPU benchmark, View split: DiffuGrasp without Global Perception (no GSP / GCP heads;
# cmap and penetration losses on the input object points): the paper's Table 4 "DiffuGrasp".
_base_: ../small_cpu.yaml
model:
  use_global_perception: false
run:
  name: small_dg_no_gp_view
