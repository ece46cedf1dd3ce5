"""The torch Dataset: fields, dtypes, camera-frame consistency, splits and batching."""

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from s2hgrasp.data.dataset import S2HGDataset, SampleBatch, collate_samples
from s2hgrasp.data.storage import open_dataset


def test_sample_fields_match_the_design_table(built):
    cfg, result = built
    ds = S2HGDataset(root=cfg.out)
    assert len(ds) == result.card.samples
    s = ds[3]
    N = cfg.cloud.object_points + cfg.cloud.table_points
    assert s.points.shape == (N, 3) and s.points.dtype == torch.float32
    assert s.point_labels.shape == (N,) and s.point_labels.dtype == torch.uint8
    assert s.object_points_full.shape == (cfg.cloud.full_points, 3)
    assert s.hand.shape == (61,) and s.table_plane.shape == (4,)
    assert s.object_pose.shape == (4, 4) and s.extrinsic.shape == (4, 4) and s.K.shape == (3, 3)
    assert s.category.dtype == torch.int64 and s.category.ndim == 0
    assert s.object_id in ds.object_ids and 0 <= s.view_id < 12 and 0 <= s.pose_id < 2
    # The stored K is the config's camera.
    np.testing.assert_allclose(s.K.numpy(), cfg.cameras.intrinsics().K, rtol=1e-6)
    # Points project into the image with that K.
    uvw = s.points.double() @ s.K.double().T
    u, v = uvw[:, 0] / uvw[:, 2], uvw[:, 1] / uvw[:, 2]
    assert u.min() > -0.5 and u.max() < cfg.cameras.width - 0.5
    assert v.min() > -0.5 and v.max() < cfg.cameras.height - 0.5
    with pytest.raises(IndexError):
        ds[len(ds)]


def test_splits_partition_the_dataset(built):
    cfg, _ = built
    full = S2HGDataset(root=cfg.out)
    for split in ("view", "object"):
        tr = S2HGDataset(root=cfg.out, split=split, subset="train")
        te = S2HGDataset(root=cfg.out, split=split, subset="test")
        assert len(tr) + len(te) == len(full) and len(te) > 0
        assert not set(tr.indices.tolist()) & set(te.indices.tolist())
    te = S2HGDataset(root=cfg.out, split="object", subset="test")
    tr = S2HGDataset(root=cfg.out, split="object", subset="train")
    assert not {tr[i].object_id for i in range(len(tr))} & {te[i].object_id for i in range(len(te))}
    with pytest.raises(ValueError, match="split"):
        S2HGDataset(root=cfg.out, split="pose")


def test_loader_batches(built):
    cfg, _ = built
    ds = S2HGDataset(root=cfg.out)
    loader = DataLoader(ds, batch_size=5, shuffle=True, collate_fn=collate_samples)
    batch = next(iter(loader))
    assert isinstance(batch, SampleBatch) and len(batch) == 5
    assert batch.points.shape[0] == 5 and batch.hand.shape == (5, 61)
    store = open_dataset(cfg.out)
    for k, i in enumerate(batch.index.tolist()):
        np.testing.assert_array_equal(batch.points[k].numpy(), store.fields["points"][i])
        assert batch.object_id[k] == store.object_ids[int(store.fields["object_index"][i])]


def test_open_dataset_refuses_an_unfinished_build(tmp_path):
    with pytest.raises(ValueError, match="not a built dataset"):
        S2HGDataset(root=tmp_path)
