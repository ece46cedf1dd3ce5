# Medium CPU benchmark, View split: the edm head (s2hgrasp_view_edm.yaml) trained on the
# medium_cams build, whose cameras stand at random distances (0.35-1.1 m) and elevations
# (10-75 degrees) instead of the paper's three rings, so the model sees the cameras users
# hold. Same objects, poses and grasps as medium_table; 3 epochs.
#   python scripts/build_dataset.py --config configs/data/medium_cams.yaml --shard 0/2  (and 1/2)
#   python scripts/train.py --config configs/medium/s2hgrasp_view_edm_cams.yaml run.num_threads=2
_base_: s2hgrasp_view_edm.yaml
data:
  root: data/built/medium_cams
run:
  name: medium_s2hgrasp_view_edm_cams
