# Small CPU benchmark, Object split (test objects never seen in training): S2HGrasp at the
# small_cpu sizes, the paper's Object-S2HGD change λ_param = 250 and λ_pe = 20.
#   python scripts/train.py --config configs/small/s2hgrasp_object.yaml
_base_: ../small_cpu.yaml
data:
  split: object
model:
  loss:
    penetration: 20.0
    param: 250.0
baseline:
  pcn:  # narrower than PCN's 128-256 / 512-1024 (2.8 s a step on one core), like small_cpu;
        # the PCN of the two-stage rows (pcn_*.yaml)
    first: [64, 128]
    second: [256, 512]
    num_coarse: 128
schedule:
  epochs: 3  # 338 steps of 16 per epoch
run:
  name: small_s2hgrasp_object
