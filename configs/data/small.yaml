# Every category, a few objects each: 24 categories x 3 objects x 4 poses x 36 views
# (~10,000 samples before dropping scenes without a valid grasp), the paper's cameras and
# clouds. Trains on 2 CPU cores. The grasps are table-aware: synthesized for this config's own
# resting poses, the table 5 mm raised (two shards in parallel, ~17 min on 2 cores):
#   python scripts/synthesize_grasps.py --objects procedural:all:0-2 --out data/grasps/small_table \
#       --table-poses configs/data/small.yaml --shard 0/2 table_min_up=0.4 precision_fraction=0.8
#   (and --shard 1/2), then
#   python scripts/build_dataset.py --config configs/data/small.yaml --shard 0/2  (and 1/2)
# Grasps synthesized without the table (data/grasps/small, README) leave only 112 of the 288
# scenes a grasp that clears the table.
name: small_table
objects: procedural:all:0-2
grasps: data/grasps/small_table
out: data/built/small_table
settle:
  poses: 4
splits:
  view_test_fraction: 0.25
  object_test_fraction: 0.34
