"""Capture preprocessing against scenes with known answers: the table plane, the object
cluster, the cleaning steps, the resampling rule, and every refusal with its message."""

import numpy as np
import pytest
from capture_scenes import BOX, DISTRACTOR_AT, make_scene, to_world
from capture_scenes import prepare_as_seen as prepare_scene
from scipy.spatial import cKDTree

from s2hgrasp.capture import InputError, PreprocessConfig
from s2hgrasp.capture.preprocess import resample


@pytest.fixture(scope="module")
def scene():
    return make_scene()


@pytest.fixture(scope="module")
def prepared(scene):
    return prepare_scene(scene.points)


def test_table_plane_is_found_and_faces_the_camera(scene, prepared):
    n, d = prepared.table_plane[:3], prepared.table_plane[3]
    true = scene.plane
    assert abs(np.linalg.norm(n) - 1) < 1e-9
    assert np.degrees(np.arccos(min(1.0, n @ true[:3]))) < 0.5
    assert abs(d - 0.45) < 0.002 and abs(d - true[3]) < 0.002  # camera 0.45 m above the table


def test_object_is_the_largest_cluster_above_the_table(scene, prepared):
    obj_world = to_world(scene, prepared.object_cloud)
    # Every object point lies on the big box, none on the distractor.
    assert np.all(np.abs(obj_world[:, :2]) <= BOX[:2] / 2 + 1e-3)
    assert np.all(obj_world[:, 2] > 0.0)
    far = np.linalg.norm(obj_world[:, :2] - DISTRACTOR_AT, axis=1)
    assert far.min() > 0.1
    # ... and all of its points above the table's 8 mm band (the analytic count).
    heights = to_world(scene, scene.points)[:, 2]
    on_box = np.all(np.abs(to_world(scene, scene.points)[:, :2]) <= BOX[:2] / 2 + 1e-6, axis=1)
    expected = int((on_box & (heights > 0.008) & (heights < 0.4)).sum())
    assert abs(len(obj_world) - expected) <= 2  # up to a point or two on the plane band edge
    assert prepared.stats.clusters == 2


def test_model_cloud_has_the_trained_counts_and_honest_labels(scene, prepared):
    assert prepared.points.shape == (2000, 3) and prepared.points.dtype == np.float32
    assert (prepared.labels == 1).sum() == 1000 and (prepared.labels == 0).sum() == 1000
    world = to_world(scene, prepared.points)
    assert np.all(np.abs(world[prepared.labels == 0, 2]) < 0.006)  # table points on the plane
    assert np.all(world[prepared.labels == 1, 2] > 0.008)
    # Shuffled: the labels are not in blocks.
    assert 0.3 < np.mean(prepared.labels[:1000]) < 0.7
    # Camera frame kept (no re-centring here): points are where the sensor saw them, moved
    # only by the noise clean-up (table points onto the plane, object points by at most
    # smooth_max_shift); without it they are the sensor's own points.
    gap = cKDTree(scene.points).query(prepared.points)[0]
    assert gap[prepared.labels == 1].max() <= PreprocessConfig().smooth_max_shift + 1e-6
    assert gap[prepared.labels == 0].max() <= PreprocessConfig().ransac_threshold
    assert prepared.stats.table_points_filled == 0  # the object lies mid-image, across
    as_measured = PreprocessConfig(smooth_neighbours=0, flatten_table=False)
    raw = prepare_scene(scene.points, config=as_measured)
    assert np.all(np.isin(raw.points.view("V12"), scene.points.view("V12")))


def test_table_points_are_cropped_around_the_object(scene):
    cfg = PreprocessConfig(table_radius=0.15)
    p = prepare_scene(scene.points, config=cfg)
    world = to_world(scene, p.table_cloud)
    foot = to_world(scene, p.object_cloud).mean(axis=0)[:2]
    assert np.linalg.norm(world[:, :2] - foot, axis=1).max() <= 0.15 + 1e-6
    assert len(p.table_cloud) < prepare_scene(scene.points).stats.table_points_near_object


def test_nan_inf_and_far_points_are_dropped(scene, prepared):
    rng = np.random.default_rng(1)
    junk = np.concatenate(
        [
            np.full((50, 3), np.nan),
            np.full((20, 3), np.inf),
            rng.normal(size=(30, 3)) * 0.1 + [0, 0, 5.0],  # far background
            rng.normal(size=(10, 3)) * 0.01 - [0, 0, 0.5],  # behind the camera
        ]
    ).astype(np.float32)
    dirty = np.concatenate([scene.points, junk])
    p = prepare_scene(dirty)
    assert p.stats.input_points == len(dirty) and p.stats.finite_points == len(dirty) - 70
    assert p.stats.in_range_points == len(scene.points)
    np.testing.assert_array_equal(p.points, prepared.points)  # the same cloud as the clean one
    np.testing.assert_array_equal(p.labels, prepared.labels)


def test_resample_rule():
    rng = np.random.default_rng(0)
    pts = np.arange(30, dtype=np.float32).reshape(10, 3)
    sub = resample(pts, count=4, rng=rng)
    assert len(np.unique(sub[:, 0])) == 4  # a subset without repeats
    more = resample(pts, count=25, rng=rng)
    assert len(more) == 25 and set(more[:, 0]) == set(pts[:, 0])  # all, plus repeats
    np.testing.assert_array_equal(more[:10], pts)


def test_small_objects_are_padded_to_the_model_size():
    scene = make_scene(object_scale=0.5, distractor=False, spacing=0.006)
    p = prepare_scene(scene.points, config=PreprocessConfig(min_object_points=50))
    assert p.stats.object_points < 1000
    assert (p.labels == 1).sum() == 1000
    assert len(np.unique(p.points[p.labels == 1], axis=0)) == p.stats.object_points


def test_seed_is_deterministic_and_matters(scene):
    a = prepare_scene(scene.points, config=PreprocessConfig(seed=3))
    b = prepare_scene(scene.points, config=PreprocessConfig(seed=3))
    c = prepare_scene(scene.points, config=PreprocessConfig(seed=4))
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)


def test_error_no_table_plane():
    blob = np.random.default_rng(0).normal(size=(3000, 3)) * 0.05 + [0, 0, 0.6]
    with pytest.raises(InputError, match="no table plane found"):
        prepare_scene(blob)


def test_error_no_object_above_the_table():
    scene = make_scene(object_scale=1.0, distractor=False)
    table_only = scene.points[to_world(scene, scene.points)[:, 2] < 0.003]
    with pytest.raises(InputError, match="no object above the table"):
        prepare_scene(table_only)


def test_error_too_few_object_points_says_how_many():
    scene = make_scene(distractor=False)
    world = to_world(scene, scene.points)
    keep = world[:, 2] < 0.003
    top = np.flatnonzero(world[:, 2] > BOX[2] - 1e-6)  # the box's top face
    near = np.argsort(np.linalg.norm(world[top, :2], axis=1))[:40]
    obj = top[near]  # 40 points in one patch around the top's centre
    keep[obj] = True
    with pytest.raises(
        InputError, match=r"too few object points: .* has 40 points, need at least 100"
    ):
        prepare_scene(scene.points[keep])


def test_error_millimetres_read_as_metres(scene):
    with pytest.raises(InputError, match="looks like millimetres.*pass --units mm"):
        prepare_scene(scene.points * 1000.0)
    with pytest.raises(InputError, match="looks like metres.*drop --units mm"):
        prepare_scene(scene.points * 1e-3, units="mm")  # a metres file read as mm
    p = prepare_scene(scene.points, units="mm")  # a mm file, scaled to metres on reading
    assert p.stats.object_points > 100


def test_error_empty_after_cleaning():
    with pytest.raises(InputError, match="no finite point"):
        prepare_scene(np.full((5, 3), np.nan))
    with pytest.raises(InputError, match="no point lies in front of the camera"):
        prepare_scene(np.array([[0, 0, -1.0], [0, 0, 9.0]]))


def test_error_wall_is_not_an_object(scene):
    # A wide vertical sheet standing on the table (a wall, a box lid): not graspable.
    E = scene.extrinsic
    y, z = np.meshgrid(np.linspace(-0.3, 0.3, 150), np.linspace(0.01, 0.3, 80))
    wall = np.stack([np.full(y.size, -0.2), y.ravel(), z.ravel()], axis=1)
    cam = (wall @ E[:3, :3].T + E[:3, 3]).astype(np.float32)
    p = prepare_scene(np.concatenate([scene.points, cam]))
    obj_world = to_world(scene, p.object_cloud)
    assert np.all(np.abs(obj_world[:, :2]) <= BOX[:2] / 2 + 1e-3)  # still the box


def test_object_select_picks_by_size_by_the_image_centre_or_by_the_camera():
    """Two objects on the table: the box the camera is aimed at, shrunk below the distractor's
    size, and the distractor to its side. "largest" takes the distractor, "centre" the box on
    the optical axis, "nearest" the one whose points lie nearest the camera."""
    scene = make_scene(object_scale=0.35)
    tree = cKDTree(scene.points[scene.is_object])

    def on_box(prepared):
        return np.mean(tree.query(prepared.object_cloud)[0] < 0.003)

    largest = prepare_scene(scene.points)
    centre = prepare_scene(scene.points, config=PreprocessConfig(object_select="centre"))
    nearest = prepare_scene(scene.points, config=PreprocessConfig(object_select="nearest"))
    assert largest.stats.object_candidates == centre.stats.object_candidates == 2
    assert on_box(largest) < 0.05 and on_box(centre) > 0.95
    # The nearer of the two, from the scene's own points.
    world = to_world(scene, scene.points)
    box = scene.points[scene.is_object].astype(float).mean(axis=0)
    small = np.all(np.abs(world[:, :2] - DISTRACTOR_AT) < 0.03, axis=1) & (world[:, 2] > 0.01)
    other = scene.points[small].astype(float).mean(axis=0)
    expect_box = np.linalg.norm(box) < np.linalg.norm(other)
    assert (on_box(nearest) > 0.95) == expect_box
    with pytest.raises(ValueError, match="object_select"):
        prepare_scene(scene.points, config=PreprocessConfig(object_select="biggest"))


def _camera_points(scene, world: np.ndarray) -> np.ndarray:
    E = scene.extrinsic
    return (world @ E[:3, :3].T + E[:3, 3]).astype(np.float32)


def _cube(size: float, at: tuple[float, float, float], spacing: float = 0.002) -> np.ndarray:
    """Points on the five upper faces of an axis-aligned cube of side ``size`` whose bottom
    centre is ``at`` (world, metres)."""
    rng = np.random.default_rng(7)
    n = int(5 * size**2 / spacing**2)
    pts = rng.uniform(-0.5, 0.5, size=(n, 3)) * size
    face = rng.integers(0, 5, size=n)
    for axis in range(2):
        pts[face == 2 * axis, axis] = -size / 2
        pts[face == 2 * axis + 1, axis] = size / 2
    pts[face == 4, 2] = size / 2
    return pts + [at[0], at[1], at[2] + size / 2]


def test_other_things_on_the_table_are_obstacles(scene, prepared):
    """The synthetic scene's distractor (a 3 cm cube 20 cm from the box) is kept as the
    obstacle cloud, every point of it above the table band, and nothing of the box."""
    world = to_world(scene, prepared.obstacle_cloud)
    assert len(world) > 100
    assert np.all(np.abs(world[:, :2] - DISTRACTOR_AT) <= 0.015 + 1e-3)
    all_world = to_world(scene, scene.points)
    on_small = np.all(np.abs(all_world[:, :2] - DISTRACTOR_AT) <= 0.015 + 1e-6, axis=1)
    expected = int((on_small & (all_world[:, 2] > 0.008)).sum())
    assert abs(prepared.stats.obstacle_points - expected) <= 2  # the 8 mm band's edge
    assert prepared.stats.obstacle_points == len(world)  # under the cap: all of them
    assert prepared.obstacle_cloud.dtype == np.float32


def test_obstacles_are_capped_and_limited_to_a_radius(scene, prepared):
    few = prepare_scene(scene.points, config=PreprocessConfig(obstacle_points=40))
    assert len(few.obstacle_cloud) == 40
    assert few.stats.obstacle_points == prepared.stats.obstacle_points
    full = {tuple(p) for p in prepared.obstacle_cloud.tolist()}
    assert all(tuple(p) in full for p in few.obstacle_cloud.tolist())  # a subset
    # The distractor's points lie 17-23 cm from the box's centroid.
    near = prepare_scene(scene.points, config=PreprocessConfig(obstacle_radius=0.1))
    off = prepare_scene(scene.points, config=PreprocessConfig(obstacle_radius=0.0))
    assert len(near.obstacle_cloud) == 0 and len(off.obstacle_cloud) == 0
    assert off.stats.obstacle_points == 0
    # The model's cloud is the same with or without obstacles.
    assert np.array_equal(off.points, prepared.points)
    assert np.array_equal(off.labels, prepared.labels)


def test_pieces_of_the_object_and_close_neighbours_are_not_obstacles(scene):
    """A patch floating beside the box (a handle seen across an occlusion gap) and a cube 1 cm
    from it (nearer than obstacle_gap) are no obstacles; a cube 5 cm away on the table is."""
    g = np.linspace(-0.015, 0.015, 12)
    gx, gz = np.meshgrid(g, g)
    # a vertical 3 × 3 cm patch 2.5 cm off the box's +y face, from 3.5 cm above the table
    floating = np.stack([gx.ravel(), np.full(gx.size, 0.055), 0.05 + gz.ravel()], axis=1)
    close = _cube(0.03, (0.0, -0.03 - 0.01 - 0.015, 0.0))  # 1 cm from the box's -y face
    apart = _cube(0.03, (-0.03 - 0.05 - 0.015, 0.0, 0.0))  # 5 cm from its -x face
    parts = {"floating": floating, "close": close, "apart": apart}
    cloud = np.concatenate([scene.points, *(_camera_points(scene, p) for p in parts.values())])
    p = prepare_scene(cloud)
    world = to_world(scene, p.obstacle_cloud)
    tree = {name: cKDTree(pts) for name, pts in parts.items()}
    hits = {name: int((t.query(world)[0] < 1e-4).sum()) for name, t in tree.items()}
    assert hits["floating"] == 0 and hits["close"] == 0
    assert hits["apart"] > 100
    # Without the gap rule the close cube counts; without the floor rule the patch does.
    loose = PreprocessConfig(obstacle_gap=0.0, obstacle_floor=1.0, obstacle_points=10**6)
    loose = prepare_scene(cloud, config=loose)
    world = to_world(scene, loose.obstacle_cloud)
    assert all((t.query(world)[0] < 1e-4).sum() > 50 for t in tree.values())
    with pytest.raises(ValueError, match="obstacle_gap"):
        PreprocessConfig(obstacle_gap=-0.01).validate()
    # With neighbours about (the cubes and the distractor) the patch is not joined to the
    # object: it may be the top of a neighbour the object hides.
    assert not np.any(cKDTree(floating).query(to_world(scene, p.object_cloud))[0] < 1e-4)


def test_a_piece_floating_beside_a_lone_object_is_joined_to_it():
    """On a table holding nothing else, fragment_gap (3 cm) joins a patch floating 2.5 cm off
    the box to the object; 0 joins nothing, 2 cm not that patch; a cube standing 5 cm away
    (a neighbour, an obstacle or not) stops the joining."""
    scene = make_scene(distractor=False)
    g = np.linspace(-0.015, 0.015, 12)
    gx, gz = np.meshgrid(g, g)
    floating = np.stack([gx.ravel(), np.full(gx.size, 0.055), 0.05 + gz.ravel()], axis=1)
    cloud = np.concatenate([scene.points, _camera_points(scene, floating)])
    piece = cKDTree(floating)

    def joined(prepared):
        return int((piece.query(to_world(scene, prepared.object_cloud))[0] < 1e-4).sum())

    lone = prepare_scene(cloud)
    plain = prepare_scene(cloud, config=PreprocessConfig(fragment_gap=0.0))
    near = prepare_scene(cloud, config=PreprocessConfig(fragment_gap=0.02))
    assert joined(lone) == len(floating) and len(lone.obstacle_cloud) == 0
    assert lone.stats.object_points == plain.stats.object_points + len(floating)
    # Joined, the piece is no second object to choose from; left apart, it is one.
    assert lone.stats.object_candidates == 1 and plain.stats.object_candidates == 2
    assert joined(plain) == 0 and joined(near) == 0
    few = prepare_scene(cloud, config=PreprocessConfig(fragment_min_points=len(floating) + 1))
    assert joined(few) == 0
    apart = _cube(0.03, (-0.03 - 0.05 - 0.015, 0.0, 0.0))
    with_cube = np.concatenate([cloud, _camera_points(scene, apart)])
    crowded = prepare_scene(with_cube)
    assert len(crowded.obstacle_cloud) > 100 and joined(crowded) == 0
    ignored = prepare_scene(with_cube, config=PreprocessConfig(obstacle_radius=0.0))
    assert len(ignored.obstacle_cloud) == 0 and joined(ignored) == 0  # still a neighbour


def test_a_sparse_capture_still_gives_its_object():
    import open3d as o3d

    sparse = make_scene(spacing=0.016)  # the box's points about 8 mm apart
    cfg = PreprocessConfig()
    p = prepare_scene(sparse.points, config=cfg)
    assert p.stats.cluster_eps > cfg.cluster_eps  # found at a wider radius
    assert prepare_scene(make_scene().points, config=cfg).stats.cluster_eps == cfg.cluster_eps
    obj_world = to_world(sparse, p.object_cloud)
    # On the box up to the smoothing's shift (its planes round the corners), none on the
    # distractor 20 cm away.
    assert np.all(np.abs(obj_world[:, :2]) <= BOX[:2] / 2 + cfg.smooth_max_shift)
    world = to_world(sparse, sparse.points)
    on_box = np.all(np.abs(world[:, :2]) <= BOX[:2] / 2 + 1e-6, axis=1)
    expected = int((on_box & (world[:, 2] > 0.008) & (world[:, 2] < 0.4)).sum())
    # All but a few lone points DBSCAN leaves as noise (random points leave gaps).
    assert expected >= cfg.min_object_points
    assert 0.95 * expected <= len(obj_world) <= expected + 2
    # At the fixed 1 cm radius the box falls apart into clusters too small to be the object.
    box = sparse.points[on_box & (world[:, 2] > 0.008)].astype(np.float64)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(box))
    labels = np.asarray(cloud.cluster_dbscan(eps=0.01, min_points=cfg.cluster_min_points))
    sizes = np.bincount(labels[labels >= 0]) if (labels >= 0).any() else np.zeros(1, int)
    assert sizes.max() < cfg.min_object_points


def test_a_cloud_too_sparse_at_every_radius_is_refused_in_one_line():
    sparse = make_scene(spacing=0.05, distractor=False)  # the box's points 2.5 cm apart
    with pytest.raises(
        InputError, match=r"as a sparse cloud, at DBSCAN eps up to 0\.03 m: "
    ) as err:
        prepare_scene(sparse.points)
    assert "\n" not in str(err.value)
