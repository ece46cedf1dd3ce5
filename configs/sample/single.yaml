# scripts/sample.py settings for one draw per grasp from the default model:
#   python scripts/sample.py --input CLOUD --out DIR --config configs/sample/single.yaml
# Every grasp is one draw of the model, guided and refined, with no choice among candidates
# and no repulsion between them: about half the sampling time of the default settings
# (configs/sample/diverse.yaml), 0.05-0.1 cm shallower in the object, but the default model's K
# draws of one cloud are then near-copies of one grasp. These are the library's defaults
# (GuidanceConfig), which eval.py's @refined runs; measured in the README ("Different grasps
# from the default model").
sampling:
  guidance:
    best_of: 1
    select: energy
    distinct: false
    settle_steps: 0
    weights:
      repulsion: 0.0
