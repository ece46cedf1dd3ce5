# medium.yaml with cameras anywhere a user might hold one: the same 36 views per scene (three
# groups of 12 around the object), each at its own seeded distance of 0.35-1.1 m from the
# object's box centre and elevation of 10-75 degrees, instead of the paper's three rings at one
# radius (distances 0.47-0.76 m, elevations ~30-60 degrees). Same objects, resting poses and
# grasps as medium.yaml, so no new synthesis (two shards in parallel, ~12 min on 2 cores):
#   python scripts/build_dataset.py --config configs/data/medium_cams.yaml --shard 0/2  (and 1/2)
# then either shard again to merge.
name: medium_cams
objects: procedural:all:0-9
grasps: data/grasps/medium_table
out: data/built/medium_cams
settle:
  poses: 4
cameras:
  distance_range: [0.35, 1.1]
  elevation_range_deg: [10.0, 75.0]
splits:
  view_test_fraction: 0.25
  object_test_fraction: 0.34
