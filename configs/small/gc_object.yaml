# Small CPU benchmark, Object split: GraspCVAE, trained like s2hgrasp_object.yaml
# (λ_param 250, λ_pe 20 × 10^4).
_base_: s2hgrasp_object.yaml
arch: graspcvae
baseline:
  graspcvae:
    loss:
      penetration: 2.0e+5
      param: 250.0
run:
  name: small_gc_object
