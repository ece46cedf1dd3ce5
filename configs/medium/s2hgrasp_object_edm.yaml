# Medium CPU benchmark, Object split: s2hgrasp_object.yaml (λ_param 250, λ_pe 20, 2 epochs) with
# the denoiser head of s2hgrasp_view_edm.yaml (output edm, σ_d = 0.2 in normalized units).
#   python scripts/train.py --config configs/medium/s2hgrasp_object_edm.yaml
_base_: s2hgrasp_object.yaml
model:
  denoiser:
    output: edm
    sigma_data: 0.2
run:
  name: medium_s2hgrasp_object_edm
