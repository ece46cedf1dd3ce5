# PCN, stage 1 of the two-stage baselines (the paper's Table 3), on Object-S2HGD: single-view
# scene cloud -> complete object surface (Chamfer loss). It generates no grasps: the validator
# reports the losses only.
_base_: s2hgrasp_object.yaml
arch: pcn
init_from: null
run:
  name: pcn_object
  val_metric_scenes: 0
