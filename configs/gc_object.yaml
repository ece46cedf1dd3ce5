# GraspCVAE (GC) on Object-S2HGD (unseen test objects): the paper's Table 1 "GC" column.
# Loss weights follow S2HGrasp's Object-S2HGD change (penetration 20, param 250).
_base_: s2hgrasp_object.yaml
arch: graspcvae
init_from: null
baseline:
  graspcvae:
    loss:
      penetration: 20.0
      param: 250.0
run:
  name: gc_object
