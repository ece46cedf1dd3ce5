"""Networks: scene encoder (PointNet++ + transformer), Global Perception, DiffuGrasp, baselines."""
