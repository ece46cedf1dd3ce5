# Small CPU benchmark, Object split: PCN, stage 1 of the two-stage rows (PCN + GC, PCN + DG).
# Scene cloud -> complete object surface (Chamfer loss); it generates no grasps, so validation
# reports losses only.
_base_: s2hgrasp_object.yaml
arch: pcn
run:
  name: small_pcn_object
  val_metric_scenes: 0
