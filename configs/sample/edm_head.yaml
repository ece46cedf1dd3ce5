# scripts/sample.py settings for a checkpoint with the edm denoiser head
# (configs/medium/s2hgrasp_view_edm.yaml), tuned on the scenes of scripts/score_example.py
# (never on a benchmark test split):
#   python scripts/sample.py --input CLOUD --out DIR --checkpoint EDM_CKPT --config configs/sample/edm_head.yaml
# Stochastic DDIM (η = 1) puts the edm head's hands on the object where the deterministic
# sampler leaves them hovering; the refinement pulls three fingertips on harder and runs longer
# with a weaker prior; best_of 4 keeps the 8 least-energy grasps of 32. Closing the fingers
# after refinement (the default's close_press) is off: its fingertips already press on, and
# closing them 1.5 or 3 mm left the 85 captures of score_example.py no better held (5.69 and
# 5.44 against 5.41 cm).
sampling:
  eta: 1.0
  guidance:
    close_press: null
    refine_steps: 100
    prior_weight: 0.3
    best_of: 4
    weights:
      penetration: 3.0
      surface_pull: 60.0
      fingertips: 60.0
