# Medium CPU benchmark, View split: s2hgrasp_view.yaml with the denoiser's head read as the
# velocity v (Ĥ_0 = sqrt(ᾱ_t) H_t − sqrt(1 − ᾱ_t) v̂), so that Ĥ_0 follows H_t at low noise.
# The plain x0 head, trained as in s2hgrasp_view.yaml, predicts the same grasp whatever its
# input H_t (its error on Ĥ_0 is the same at t = 0 as at t = T): one grasp per cloud. 3 epochs.
#   python scripts/train.py --config configs/medium/s2hgrasp_view_v.yaml
_base_: s2hgrasp_view.yaml
model:
  denoiser:
    output: v
schedule:
  epochs: 3  # 1278 steps of 16 per epoch at ~1.5 steps/s on one core: ~45 min
run:
  name: medium_s2hgrasp_view_v
