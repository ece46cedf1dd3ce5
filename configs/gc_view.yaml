# GraspCVAE (GC): GraspTTA's conditional VAE without test-time adaptation, on View-S2HGD.
# The paper's Table 1 "GC" column and Table 4 "CVAE" row; data, optimizer and schedule as
# S2HGrasp's (s2hgrasp_view.yaml), no GSP initialisation.
_base_: s2hgrasp_view.yaml
arch: graspcvae
init_from: null
run:
  name: gc_view
