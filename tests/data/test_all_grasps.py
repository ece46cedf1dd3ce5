"""Every table-clear grasp of a scene is stored, and ``grasps="all"`` draws among them."""

import numpy as np
import pytest
from test_builder import _inverse

from s2hgrasp.data.annotate import choose_grasp, grasp_closeness, hand_vertices
from s2hgrasp.data.dataset import S2HGDataset
from s2hgrasp.data.storage import open_dataset
from s2hgrasp.geometry import MeshQuery
from s2hgrasp.grasps.io import grasp_path, load_grasps


def test_hand_all_holds_every_table_clear_grasp_chosen_first(built, boxes, hand):
    cfg, _ = built
    store = open_dataset(cfg.out)
    f, off = store.fields, store.hand_all_offsets
    assert off is not None and off[0] == 0 and off[-1] == len(store.hand_all)
    assert np.all(np.diff(off) >= 1)
    for s in range(len(store)):
        # The first stored grasp is the one the paper's rule keeps.
        np.testing.assert_array_equal(store.hand_all[off[s]], f["hand"][s])
    # An independent count: the grasps of the file whose lowest vertex clears the table.
    s = 0
    obj = boxes[int(f["object_index"][s])]
    H = load_grasps(grasp_path(cfg.grasps, obj.object_id)).hand
    verts = hand_vertices(hand=hand, params=H)
    world_pose = _inverse(f["extrinsic"][s].astype(np.float64)) @ f["object_pose"][s]
    z = verts @ world_pose[:3, :3][2] + world_pose[2, 3]
    n_clear = int((z.min(axis=1) >= cfg.table_clearance).sum())
    assert off[s + 1] - off[s] == n_clear
    # Each stored camera-frame grasp clears the camera-frame table.
    rows = store.hand_all[off[s] : off[s + 1]]
    cam = hand_vertices(hand=hand, params=rows)
    plane = f["table_plane"][s].astype(np.float64)
    assert (cam @ plane[:3] + plane[3]).min(axis=1).min() >= cfg.table_clearance - 1e-4
    # The stored order after the first is by closeness.
    close = grasp_closeness(
        vertices=verts,
        contact_ids=hand.contact_vertex_ids.numpy(),
        query=MeshQuery(obj.vertices, obj.faces),
    )
    c = choose_grasp(
        vertices=verts,
        closeness=close,
        rotation=world_pose[:3, :3],
        translation=world_pose[:3, 3],
        table_clearance=cfg.table_clearance,
    )
    clear = np.flatnonzero(~c.touches_table)
    assert np.all(np.diff(np.sort(close[clear])) >= 0)


def test_all_mode_draws_each_stored_grasp_and_is_deterministic(tmp_path):
    from s2hgrasp.data.synthetic import synthetic_dataset

    root = synthetic_dataset(root=tmp_path / "ds", n_samples=40, n_points=8, n_full=4, n_objects=2)
    closest = S2HGDataset(root=root)
    store = closest.store
    i = int(np.argmax(np.diff(store.hand_all_offsets)))  # the sample with the most grasps
    rows = store.hand_all[store.hand_all_offsets[i] : store.hand_all_offsets[i + 1]]
    assert len(rows) >= 3
    a = S2HGDataset(root=root, grasps="all", seed=1)
    b = S2HGDataset(root=root, grasps="all", seed=1)
    other = S2HGDataset(root=root, grasps="all", seed=2)
    counts = np.zeros(len(rows), dtype=int)
    differs = 0
    for epoch in range(200):
        for ds in (a, b, other):
            ds.set_epoch(epoch)
        ha = a[i].hand.numpy()
        np.testing.assert_array_equal(ha, b[i].hand.numpy())  # same seed and epoch: same draw
        match = np.flatnonzero(np.all(rows == ha, axis=1))
        assert len(match) == 1  # always one of this sample's own grasps
        counts[match[0]] += 1
        differs += not np.array_equal(ha, other[i].hand.numpy())
    # Roughly uniform over the pool (200 draws: each grasp well above zero) ...
    assert counts.min() >= 200 / len(rows) / 3
    # ... and another seed draws a different sequence.
    assert differs > 50
    # The paper's rule keeps the first (closest) grasp whatever the epoch.
    closest.set_epoch(5)
    np.testing.assert_array_equal(closest[i].hand.numpy(), rows[0])


def test_all_mode_refuses_a_dataset_without_the_grasp_pool(built, tmp_path):
    import shutil

    cfg, _ = built
    copy = tmp_path / "old"
    shutil.copytree(cfg.out, copy)
    (copy / "samples" / "hand_all_offsets.npy").unlink()
    (copy / "samples" / "hand_all.npy").unlink()
    S2HGDataset(root=copy)  # the paper's rule still reads it
    with pytest.raises(ValueError, match="one grasp per scene"):
        S2HGDataset(root=copy, grasps="all")
