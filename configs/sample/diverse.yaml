# scripts/sample.py settings for different grasps of one cloud from the default model, and
# sample.py's default for that model (loaded when --config names no other file):
#   python scripts/sample.py --input CLOUD --out DIR [--config configs/sample/diverse.yaml]
# The default model's denoiser follows the cloud, not its start noise, so its K draws are one
# grasp. Here 4 × K candidates are refined with a weak repulsion between them (wrists 3 cm and
# orientations 30° apart push away), then settle for 15 more steps without it, and the K
# returned are chosen by the holding critic with near-copies of an already chosen grasp passed
# over (distinct: greedy non-maximum suppression). The candidates are drawn with 10 steps of
# DPM-Solver++, the last 2 guided (as good as 50 DDIM steps with the last 5 guided, at three
# quarters of the time). One and a half to two and a half times the sampling time of one draw
# per grasp (configs/sample/single.yaml, the library's defaults) on two cores (the candidates
# are refined in one batch); 0.05-0.1 cm deeper in the object. Measured in the README
# ("Different grasps from the default model").
sampling:
  sampler: dpmsolver++
  steps: 10
  guidance:
    last_steps: 2
    best_of: 4
    select: critic
    distinct: true
    settle_steps: 15
    weights:
      repulsion: 0.1
