# Medium CPU benchmark, Object split (test objects never seen in training): Ours as
# s2hgrasp_view.yaml with the paper's Object-S2HGD loss change (λ_param 250, λ_pe 20).
#   python scripts/train.py --config configs/medium/s2hgrasp_object.yaml
_base_: s2hgrasp_view.yaml
data:
  split: object
model:
  loss:
    penetration: 20.0
    param: 250.0
schedule:
  epochs: 2  # 1190 steps of 16 per epoch
run:
  val_every_steps: 250
  name: medium_s2hgrasp_object
