# Every category, ten objects each: 24 categories x 10 objects x 4 poses x 36 views (~34,000
# samples before dropping scenes without a valid grasp), the paper's cameras and clouds; about
# 3.3x the objects of small.yaml. Table-aware grasps, as small.yaml. Two shards in parallel on
# 2 cores (the small build's rates, scaled by objects: ~1 h of synthesis and ~1 h of building
# on an idle machine; both resume after a kill):
#   python scripts/synthesize_grasps.py --objects procedural:all:0-9 --out data/grasps/medium_table \
#       --table-poses configs/data/medium.yaml --shard 0/2 table_min_up=0.4 precision_fraction=0.8
#   (and --shard 1/2), then
#   python scripts/build_dataset.py --config configs/data/medium.yaml --shard 0/2  (and 1/2)
name: medium_table
objects: procedural:all:0-9
grasps: data/grasps/medium_table
out: data/built/medium_table
settle:
  poses: 4
splits:
  view_test_fraction: 0.25
  object_test_fraction: 0.34
