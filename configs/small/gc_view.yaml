# Small CPU benchmark, View split: GraspCVAE (GraspTTA's CVAE, no test-time adaptation) at its
# own sizes, trained like ../small_cpu.yaml (data, batch, optimizer, epochs, λ_pe × 10^4).
_base_: ../small_cpu.yaml
arch: graspcvae
baseline:
  graspcvae:
    loss:
      penetration: 1.5e+5
run:
  name: small_gc_view
