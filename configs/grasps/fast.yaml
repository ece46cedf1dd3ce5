# Tiny settings for tests and smoke runs: few candidates, few steps, coarse grid.
_base_: default.yaml
batch_size: 8
rounds: 1
iterations: 30
sdf_resolution: 32
surface_samples: 512
object_points: 256
score_top: 4
sim_chunk: 4
