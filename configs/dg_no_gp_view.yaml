# DiffuGrasp without Global Perception (no GSP / GCP heads, P^C = the input object points) on
# View-S2HGD: the paper's Table 4 "DiffuGrasp" row. Nothing to pre-train, so no init_from.
_base_: s2hgrasp_view.yaml
init_from: null
model:
  use_global_perception: false
run:
  name: dg_no_gp_view
