# Small CPU benchmark, View split: GraspCVAE (GraspTTA's CVAE, no test-time adaptation) at its
# own sizes, trained like ../small_cpu.yaml (data, batch, optimizer, epochs).
_base_: ../small_cpu.yaml
arch: graspcvae
run:
  name: small_gc_view
