# Medium CPU benchmark, Object split: GraspCVAE trained like s2hgrasp_object.yaml (the same
# data, every grasp of a scene, schedule and λ_param 250 / λ_pe 20).
#   python scripts/train.py --config configs/medium/gc_object.yaml
_base_: s2hgrasp_object.yaml
arch: graspcvae
baseline:
  graspcvae:
    loss:
      penetration: 20.0
      param: 250.0
run:
  name: medium_gc_object
