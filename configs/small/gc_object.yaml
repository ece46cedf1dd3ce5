# Small CPU benchmark, Object split: GraspCVAE, trained like s2hgrasp_object.yaml
# (λ_param 250, λ_pe 20).
_base_: s2hgrasp_object.yaml
arch: graspcvae
baseline:
  graspcvae:
    loss:
      penetration: 20.0
      param: 250.0
run:
  name: small_gc_object
