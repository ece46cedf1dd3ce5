"""The training loop asks a dataset with a grasp pool for a new draw every epoch."""

from tiny_task import TinyDataset, build_tiny, tiny_config

from s2hgrasp.engine.train import fit


class _EpochRecording(TinyDataset):
    def __init__(self, n: int) -> None:
        super().__init__(n)
        self.epochs: list[int] = []

    def set_epoch(self, epoch: int) -> None:
        self.epochs.append(epoch)


def test_fit_sets_the_dataset_epoch_and_a_resume_continues_it(tmp_path):
    data = _EpochRecording(20)
    cfg = tiny_config(tmp_path, "pool", schedule={"epochs": 3})
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=data)
    assert data.epochs == [0, 1, 2]
    # Extend the finished run by two epochs: the resumed loop starts at epoch 3.
    again = _EpochRecording(20)
    cfg5 = tiny_config(tmp_path, "pool", schedule={"epochs": 5})
    fit(cfg=cfg5, model=build_tiny(cfg5), train_set=again, resume=res.last_checkpoint)
    assert again.epochs == [3, 4]
