# Small CPU benchmark, Object split: PCN + GC (the paper's Table 3). GraspCVAE on the completed
# cloud (scene cloud ∪ completion) of the frozen PCN of pcn_object.yaml; train that first.
_base_: gc_object.yaml
arch: pcn_gc
init_from: runs/small_pcn_object/ckpt_last.pt
run:
  name: small_pcn_gc_object
