"""From a raw single-view capture to the model's input cloud (S2HGrasp's scene convention).

The model was trained on S2HGD-style views (docs/design.md, "A dataset sample"): a
camera-frame cloud (OpenCV axes, metres) of ``object_points`` points on the object plus
``table_points`` points on the table, each set drawn from the view's pixels of that label. A
real capture has no labels and carries what the renderer never produced (missing pixels, far
background, other things on the table), so it goes through these steps, each with its own
clear failure:

1. drop NaN / inf points; an empty remainder is an error;
2. units check: with metres assumed, a median distance from the camera above
   ``mm_median_distance`` (20) is almost surely millimetres; with millimetres assumed, a median
   under 2 cm is almost surely metres;
3. drop points behind the camera or farther than ``max_distance`` (nearer than
   ``min_distance``);
4. the table: the plane with most inliers, by open3d's RANSAC ``segment_plane`` (on at most
   ``ransac_max_points`` points), refit by least squares to its inliers, oriented so that its
   normal points to the camera side (up, away from the table; the camera looks down at it). A
   plane with fewer than ``min_table_points`` inliers or a ``min_table_fraction`` share of the
   cloud (20 %: a table top fills most of a grasping view, while any slice through a blob of
   clutter holds only a few per cent), or one passing within ``min_camera_height`` of the
   camera, is "no table found";
5. the object: points ``object_min_height``..``object_max_height`` above the plane, clustered
   by DBSCAN (open3d ``cluster_dbscan``, radius ``cluster_eps``); clusters wider than
   ``max_object_extent`` (a wall, a person) are skipped, and the largest remaining cluster is
   the object. None is "no object above the table"; fewer than ``min_object_points`` points is
   "too few object points" with the count;
6. the table points kept are the plane's inliers within ``table_radius`` of the object's foot
   (its centroid projected on the plane): 0.6 m, the half-size of the dataset builder's table
   slab, so the table patch matches what training views could see;
7. resample like the dataset builder (``s2hgrasp.data.builder.sample_cloud``): without
   replacement when a set has enough points, else all of them plus repeats drawn with
   replacement; shuffle, so order reveals no label.

The cloud stays in the camera frame: the model re-centres internally (docs/design.md), so no
transform is applied here. Everything random is seeded by ``seed``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from s2hgrasp.capture.errors import InputError

__all__ = [
    "PreparedScene",
    "PreprocessConfig",
    "PreprocessStats",
    "check_units",
    "fit_table_plane",
    "prepare_scene",
    "resample",
]

LABEL_TABLE = 0
LABEL_OBJECT = 1


@dataclasses.dataclass
class PreprocessConfig:
    """Every threshold of the capture clean-up (metres unless named otherwise).

    object_points / table_points: the model's cloud sizes (1000 + 1000 by default).
    """

    object_points: int = 1000
    table_points: int = 1000
    min_distance: float = 0.05
    max_distance: float = 2.0
    mm_median_distance: float = 20.0  # in the stated unit: above this "metres" look like mm
    ransac_threshold: float = 0.006  # plane inlier distance
    ransac_iterations: int = 1000
    ransac_max_points: int = 50000
    min_table_points: int = 100
    min_table_fraction: float = 0.2  # of the in-range points; training views hold ~90 %
    min_camera_height: float = 0.05  # the camera must stand at least this far off the plane
    object_min_height: float = 0.008  # points closer to the plane belong to the table
    object_max_height: float = 0.40
    cluster_eps: float = 0.01
    cluster_min_points: int = 10
    max_object_extent: float = 0.5
    min_object_points: int = 100
    table_radius: float = 0.6
    seed: int = 0


@dataclasses.dataclass(frozen=True)
class PreprocessStats:
    """Point counts after each step (for the output JSON and for debugging a capture)."""

    input_points: int
    finite_points: int
    in_range_points: int
    table_inliers: int
    above_table_points: int
    clusters: int
    object_points: int
    table_points_near_object: int


@dataclasses.dataclass(frozen=True)
class PreparedScene:
    """The model's input and what it was cut from, camera frame, metres.

    points: (N, 3) float32, N = object_points + table_points, shuffled.
    labels: (N,) uint8, 1 object / 0 table (from the segmentation, for display only).
    table_plane: (4,) float64 (n, d) with n·x + d = 0, |n| = 1, n pointing to the camera side.
    object_cloud: (M, 3) float32, every point of the object cluster.
    table_cloud: (T, 3) float32, the table inliers within ``table_radius`` of the object.
    """

    points: np.ndarray
    labels: np.ndarray
    table_plane: np.ndarray
    object_cloud: np.ndarray
    table_cloud: np.ndarray
    stats: PreprocessStats

    def heights(self, points: np.ndarray) -> np.ndarray:
        """(K, 3) points -> (K,) signed distance above the table plane."""
        return np.asarray(points, dtype=np.float64) @ self.table_plane[:3] + self.table_plane[3]


def check_units(points: np.ndarray, *, units: str, config: PreprocessConfig) -> None:
    """Refuse a cloud whose scale contradicts its stated units.

    points: (N, 3) finite camera-frame points already scaled to metres from ``units``.
    """
    if len(points) == 0:
        return
    median_m = float(np.median(np.linalg.norm(points, axis=1)))
    if units == "m" and median_m > config.mm_median_distance:
        raise InputError(
            f"the cloud looks like millimetres (median distance {median_m:.1f} from the camera, "
            f"read as metres); pass --units mm"
        )
    if units == "mm" and median_m * 1000.0 < config.mm_median_distance:
        raise InputError(
            f"the cloud looks like metres (median distance {median_m * 1000.0:.3f} read as "
            f"millimetres); drop --units mm"
        )


def fit_table_plane(
    points: np.ndarray, *, config: PreprocessConfig
) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane of an (N, 3) cloud: ((4,) plane, (N,) bool inlier mask), normal to camera.

    Raises ``InputError`` when no plane qualifies as a table (see the module docstring).
    """
    import open3d as o3d

    n = len(points)
    rng = np.random.default_rng(config.seed)
    subset = points
    if n > config.ransac_max_points:
        subset = points[rng.choice(n, size=config.ransac_max_points, replace=False)]
    if len(subset) < 3:
        raise InputError(f"no table plane found: only {n} points")
    o3d.utility.random.seed(config.seed)
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(subset.astype(np.float64)))
    model, _ = cloud.segment_plane(
        distance_threshold=config.ransac_threshold,
        ransac_n=3,
        num_iterations=config.ransac_iterations,
    )
    plane = np.asarray(model, dtype=np.float64)
    norm = np.linalg.norm(plane[:3])
    if not np.isfinite(plane).all() or norm < 1e-9:
        raise InputError("no table plane found (RANSAC returned no plane)")
    plane = plane / norm
    inliers = np.abs(points @ plane[:3] + plane[3]) < config.ransac_threshold
    if inliers.sum() >= 3:
        # Least-squares refit: the normal is the direction of least spread of the inliers.
        on = points[inliers].astype(np.float64)
        centre = on.mean(axis=0)
        normal = np.linalg.svd(on - centre, full_matrices=False)[2][-1]
        plane = np.concatenate([normal, [-normal @ centre]])
        inliers = np.abs(points @ plane[:3] + plane[3]) < config.ransac_threshold
    if plane[3] < 0:  # the camera (origin) must lie on the positive side
        plane = -plane
    count = int(inliers.sum())
    needed = max(config.min_table_points, int(np.ceil(config.min_table_fraction * n)))
    if count < needed:
        raise InputError(
            f"no table plane found: the best plane holds {count} of {n} points "
            f"(need at least {needed})"
        )
    if plane[3] < config.min_camera_height:
        raise InputError(
            f"no table plane found: the best plane passes {plane[3] * 100:.1f} cm from the "
            f"camera (a table lies at least {config.min_camera_height * 100:.0f} cm below it)"
        )
    return plane, inliers


def _object_cluster(points: np.ndarray, *, config: PreprocessConfig) -> tuple[np.ndarray, int]:
    """The largest DBSCAN cluster of graspable size: (M,) indices into ``points``, #clusters."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    labels = np.asarray(
        cloud.cluster_dbscan(eps=config.cluster_eps, min_points=config.cluster_min_points)
    )
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    for k in np.argsort(-counts, kind="stable"):
        members = np.flatnonzero(labels == ids[k])
        extent = np.ptp(points[members], axis=0).max()
        if extent <= config.max_object_extent:
            return members, len(ids)
    return np.zeros(0, dtype=np.int64), len(ids)


def resample(points: np.ndarray, *, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` rows of (M, 3) ``points``: a subset when M >= count, else all plus repeats."""
    m = len(points)
    if m >= count:
        return points[rng.choice(m, size=count, replace=False)]
    extra = rng.choice(m, size=count - m, replace=True)
    return np.concatenate([points, points[extra]])


def prepare_scene(
    points: np.ndarray, *, units: str = "m", config: PreprocessConfig | None = None
) -> PreparedScene:
    """Clean, segment and resample one capture (the steps of the module docstring).

    points: (N, 3) float camera-frame metres (already scaled from ``units``; NaN / inf allowed).
    units: the unit the file was read in, for the units check only.
    """
    config = PreprocessConfig() if config is None else config
    points = np.asarray(points, dtype=np.float32)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"a point cloud must be (N, 3), got {points.shape}")
    n_input = len(points)
    points = points[np.isfinite(points).all(axis=1)]
    n_finite = len(points)
    if n_finite == 0:
        raise InputError(f"the cloud has no finite point ({n_input} points, all NaN or inf)")
    check_units(points, units=units, config=config)
    dist = np.linalg.norm(points, axis=1)
    keep = (points[:, 2] > 0) & (dist >= config.min_distance) & (dist <= config.max_distance)
    points = points[keep]
    if len(points) == 0:
        raise InputError(
            f"no point lies in front of the camera between {config.min_distance} m and "
            f"{config.max_distance} m ({n_finite} finite points)"
        )
    plane, inliers = fit_table_plane(points, config=config)
    heights = points @ plane[:3].astype(np.float32) + np.float32(plane[3])
    above_mask = (heights > config.object_min_height) & (heights < config.object_max_height)
    above = points[above_mask]
    if len(above) == 0:
        raise InputError(
            f"no object above the table: no point lies {config.object_min_height * 100:.1f}–"
            f"{config.object_max_height * 100:.0f} cm above the plane"
        )
    members, n_clusters = _object_cluster(above, config=config)
    if len(members) == 0:
        raise InputError(
            f"no object above the table: {len(above)} points above the plane form no cluster "
            f"of graspable size (DBSCAN eps {config.cluster_eps} m, "
            f"min {config.cluster_min_points} points)"
        )
    obj = above[members]
    if len(obj) < config.min_object_points:
        raise InputError(
            f"too few object points: the object above the table has {len(obj)} points, "
            f"need at least {config.min_object_points}"
        )
    centre = obj.mean(axis=0).astype(np.float64)
    foot = centre - (centre @ plane[:3] + plane[3]) * plane[:3]
    table = points[inliers]
    table = table[np.linalg.norm(table - foot, axis=1) <= config.table_radius]
    if len(table) < config.min_table_points:
        raise InputError(
            f"too few table points near the object: {len(table)} within "
            f"{config.table_radius} m, need at least {config.min_table_points}"
        )
    rng = np.random.default_rng(config.seed)
    chosen = np.concatenate(
        [
            resample(obj, count=config.object_points, rng=rng),
            resample(table, count=config.table_points, rng=rng),
        ]
    )
    labels = np.repeat(
        np.array([LABEL_OBJECT, LABEL_TABLE], dtype=np.uint8),
        [config.object_points, config.table_points],
    )
    order = rng.permutation(len(chosen))
    stats = PreprocessStats(
        input_points=n_input,
        finite_points=n_finite,
        in_range_points=len(points),
        table_inliers=int(inliers.sum()),
        above_table_points=len(above),
        clusters=n_clusters,
        object_points=len(obj),
        table_points_near_object=len(table),
    )
    return PreparedScene(
        points=chosen[order].astype(np.float32),
        labels=labels[order],
        table_plane=plane,
        object_cloud=obj.astype(np.float32),
        table_cloud=table.astype(np.float32),
        stats=stats,
    )
