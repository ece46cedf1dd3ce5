# Medium CPU benchmark, View split: s2hgrasp_view_v.yaml with the head preconditioned for the
# data's spread (output edm, σ_d = 0.2 in normalized units; the 61-vectors of the medium View
# train split have a per-coordinate std of about 0.17).
#   python scripts/train.py --config configs/medium/s2hgrasp_view_edm.yaml
_base_: s2hgrasp_view_v.yaml
model:
  denoiser:
    output: edm
    sigma_data: 0.2
run:
  name: medium_s2hgrasp_view_edm
