# S2HGrasp on Object-S2HGD (test objects never seen in training), the paper's settings: as
# View-S2HGD except λ_pe = 20 and λ_param = 250 (sec. 5, "Implementation Details"), and GSP
# pre-trained on this split's training data:
#   python scripts/train.py --config configs/s2hgrasp_object.yaml stage=gsp_pretrain run.name=gsp_object
#   python scripts/train.py --config configs/s2hgrasp_object.yaml
_base_: s2hgrasp_view.yaml
init_from: runs/gsp_object/ckpt_last.pt
data:
  split: object
model:
  loss:
    penetration: 20.0
    param: 250.0
run:
  name: s2hgrasp_object
