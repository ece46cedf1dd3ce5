# The paper's S2HGD size: ~1,700 objects x 10 poses x 36 views (about 99,000 kept samples in
# the paper). The procedural library has 24 categories; 70 objects each gives 1,680 objects.
# For OakInk-style meshes (~35 categories) point `objects` at the folder instead.
# Everything else is the default recipe (10 poses from a 20 cm drop, 36 cameras at
# 0.25 / 0.45 / 0.65 m, 640x480, 1000 + 1000 points). Build as a cluster array job:
#   python scripts/build_dataset.py --config configs/data/paper.yaml --shard $K/64
name: paper
objects: procedural:all:0-69
grasps: data/grasps/paper
out: data/built/paper
