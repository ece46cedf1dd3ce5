# PCN + GC (the paper's Table 3): GraspCVAE trained on the completed cloud (the input scene
# cloud ∪ the PCN completion) of a frozen PCN. Train configs/pcn_object.yaml first.
_base_: s2hgrasp_object.yaml
arch: pcn_gc
init_from: runs/pcn_object/ckpt_last.pt
baseline:
  graspcvae:
    loss:
      penetration: 20.0
      param: 250.0
run:
  name: pcn_gc_object
