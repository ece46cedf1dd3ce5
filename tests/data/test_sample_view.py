"""Sample pictures: the re-cast depth image is the one the stored cloud came from."""

import numpy as np

from s2hgrasp.data.dataset import S2HGDataset
from s2hgrasp.viz.sample_view import render_sample_pictures, sample_depth


def test_recast_depth_reproduces_the_stored_points(built, boxes):
    cfg, _ = built
    ds = S2HGDataset(root=cfg.out)
    for i in (0, len(ds) // 2, len(ds) - 1):
        s = ds[i]
        obj = boxes[ds.object_ids.index(s.object_id)]
        depth = sample_depth(
            sample=s,
            vertices=obj.vertices,
            faces=obj.faces,
            table_size=cfg.table_size,
            width=cfg.cameras.width,
            height=cfg.cameras.height,
        )
        assert depth.shape == (cfg.cameras.height, cfg.cameras.width)
        pts = s.points.double().numpy()
        uvw = pts @ s.K.double().numpy().T
        u = np.rint(uvw[:, 0] / uvw[:, 2]).astype(int)
        v = np.rint(uvw[:, 1] / uvw[:, 2]).astype(int)
        np.testing.assert_allclose(depth[v, u], pts[:, 2], atol=1e-5)


def test_pictures_are_written(built, boxes, hand, tmp_path):
    cfg, _ = built
    pics = render_sample_pictures(
        root=cfg.out, indices=[0, 5], out_dir=tmp_path, objects=boxes, hand=hand
    )
    assert [p.index for p in pics] == [0, 5]
    assert all(p.path.is_file() and p.path.stat().st_size > 10_000 for p in pics)
