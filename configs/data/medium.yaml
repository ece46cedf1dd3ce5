# Every category, ten objects each: 24 categories x 10 objects x 4 poses x 36 views; 27,396
# samples of 200 objects kept (scenes without a table-clear grasp are dropped), the paper's
# cameras and clouds. Table-aware grasps, as small.yaml. Two shards in parallel on 2 cores
# (measured: ~1 h of synthesis at 28 s per object per shard, 11 min of building; both resume
# after a kill):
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
