# Small CPU benchmark, View split: Ours trained on every table-clear grasp of each scene (a
# fresh draw per epoch) instead of the paper's one closest grasp; otherwise ../small_cpu.yaml.
_base_: ../small_cpu.yaml
data:
  grasps: all
run:
  name: small_s2hgrasp_view_all
