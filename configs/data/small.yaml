# Every category, a few objects each: 24 categories x 3 objects x 4 poses x 36 views
# (~10,000 samples), the paper's cameras and clouds. Trains on 2 CPU cores.
name: small
objects: procedural:all:0-2
grasps: data/grasps/small
out: data/built/small
settle:
  poses: 4
splits:
  view_test_fraction: 0.25
  object_test_fraction: 0.34
