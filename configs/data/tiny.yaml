# A few objects and views: builds in well under a minute on 2 cores; used by tests and demos.
# 4 objects (2 categories x 2, so both splits have test objects) x 2 poses x 12 cameras
# (3 rings of 4, 90 degrees apart) at 320x240.
name: tiny
objects: procedural:mug,box:0,1
grasps: data/grasps/tiny
out: data/built/tiny
settle:
  poses: 2
cameras:
  per_ring: 4
  width: 320
  height: 240
cloud:
  full_points: 1024
splits:
  view_test_fraction: 0.5
  object_test_fraction: 0.5
