# S2HGrasp on View-S2HGD, the paper's settings (sec. 5, "Implementation Details"): Adam,
# lr 1e-4 halved after epochs 100 / 160 / 180, 200 epochs, batch 60, 2000-point clouds, loss
# weights λ_GSP 5, λ_GCP 2, λ_param 300, λ_V 15, λ_cmap 300, λ_pe 15, λ_pl 1 (the model's
# defaults; λ_pe weighs L_penetr in cm², config_version 2). Everything else is a dataclass
# default (s2hgrasp/engine/config.py).
#
# The paper pre-trains the GSP module for 200 epochs first:
#   python scripts/train.py --config configs/s2hgrasp_view.yaml stage=gsp_pretrain run.name=gsp_view
#   python scripts/train.py --config configs/s2hgrasp_view.yaml
# (without pre-training: init_from=null). On several GPUs, batch 60 per process:
#   torchrun --nproc_per_node 4 scripts/train.py --config configs/s2hgrasp_view.yaml
config_version: 2  # the base of every training config: read as written
stage: full
init_from: runs/gsp_view/ckpt_last.pt
data:
  root: data/built/paper
  split: view
  batch_size: 60
  val_batch_size: 60
  num_workers: 4
  max_val_samples: 2000  # validation losses on a fixed subset; full evaluation is separate
optim:
  name: adam
  lr: 1.0e-4
schedule:
  epochs: 200
  milestones: [100, 160, 180]
  gamma: 0.5
run:
  name: s2hgrasp_view
  device: auto
  val_every_epochs: 10
  val_metric_scenes: 64
  keep_every_epochs: 50
  ckpt_every_steps: 1000
