# S2HGrasp on the `small` dataset (configs/data/small.yaml: 24 categories x 3 objects x 4 poses
# x 36 views, table-aware grasps), View-S2HGD split, sized for 2 CPU cores: a narrower encoder
# and denoiser, batch 16, no GSP pre-training stage, 3 epochs, one quick validation at the end.
# The "ours / View" row of the small CPU benchmark (configs/small/ holds the other rows):
#   python scripts/build_dataset.py --config configs/data/small.yaml
#   python scripts/train.py --config configs/small_cpu.yaml
_base_: s2hgrasp_view.yaml
init_from: null
data:
  root: data/built/small_table
  batch_size: 16
  val_batch_size: 32
  num_workers: 0
  max_train_samples: null  # all View-train samples of `small`
  max_val_samples: 256
model:
  encoder:
    sa1_samples: 256
    sa1_mlp: [32, 32, 64]
    sa2_samples: 64
    sa2_mlp: [64, 64, 128]
    token_dim: 128
    global_dim: 256
  denoiser:
    dim: 128
    heads: 4
    layers: 2
    ff_dim: 256
    hand_vertices: 32
  perception:
    num_coarse: 128
optim:
  lr: 5.0e-4
schedule:
  epochs: 3  # 383 steps of 16 per epoch at ~0.9 steps/s on one core: ~22 min
  milestones: [2]
run:
  name: small_cpu
  device: cpu
  val_every_epochs: 3
  val_metric_scenes: 32
  val_steps: 20
  keep_every_epochs: 0
  ckpt_every_steps: 50
  log_every_steps: 10
