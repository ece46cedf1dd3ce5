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
4. the table: the plane with most inliers, by RANSAC (``ransac_iterations`` seeded triples,
   each counted on ``ransac_score_points`` seeded points), refit by least squares to its
   inliers until they stop changing (at most ``PLANE_REFITS`` times), oriented so that its
   normal points to the camera side (up, away from the table; the camera looks down at it). A
   plane with fewer than ``min_table_points`` inliers or a ``min_table_fraction`` share of the
   cloud (20 %: a table top fills most of a grasping view, while any slice through a blob of
   clutter holds only a few per cent), or one passing within ``min_camera_height`` of the
   camera, is "no table found";
5. the object: points ``object_min_height``..``object_max_height`` above the plane, clustered
   by DBSCAN (open3d ``cluster_dbscan``, radius ``cluster_eps``; where that finds no object of
   ``min_object_points``, as in a sparse or voxel-downsampled cloud, again at the wider radii
   of ``CLUSTER_WIDER``, the first that finds one kept); clusters wider than
   ``max_object_extent`` (a wall, a person) are skipped, and of the rest ``object_select``
   picks the object: "largest" (the default), "centre" (the one of at least
   ``min_object_points`` points whose centroid lies nearest the optical axis: what the camera
   was pointed at) or "nearest" (the one nearest the camera); ``stats.object_candidates``
   counts the clusters of graspable size, so a caller can say when there was a choice. None is
   "no object above the table"; fewer than ``min_object_points`` points is "too few object
   points" with the count. When nothing else stands on the table near the object (see
   the obstacles, below), the clusters of at least ``fragment_min_points`` (100) points that float
   above the table (lowest point more than ``obstacle_floor`` up) within ``fragment_gap``
   (3 cm) of the object are joined to it: pieces of the object that DBSCAN split off across an
   occlusion gap (the duck's head seen from above, a mug's far rim through its opening); with
   neighbours about (another cluster standing on the table within ``NEIGHBOUR_RADIUS``, 30 cm,
   however near the object), such a piece may be the top of one whose foot the object hides.
   The points of the other clusters of at least ``obstacle_min_points`` points that stand on
   the table (lowest point within ``obstacle_floor`` of it) and keep ``obstacle_gap`` (1.5 cm)
   from the object — a neighbouring object, not a piece of the object split off across an occlusion
   gap, which floats or lies close — within ``obstacle_radius`` of the object's centroid are kept as
   ``obstacle_cloud``: guidance keeps the hand out of them (``s2hgrasp.guidance``); the model
   never sees them. A neighbour nearer than ``obstacle_gap``, or one touching the object
   (DBSCAN then joins the two), is not an obstacle;
   Before clustering, points that hang in the air along the camera's rays between a nearer and a
   farther surface (flying pixels at the object's outline, a "veil" behind its rim) are
   dropped: a point is a veil point when, among its neighbours in the image (nearest in the
   angle from the optical axis, within ``veil_neighbour_radius`` pixel pitches, the pitch
   measured from the cloud itself), one lies nearer and one farther along its ray by more than
   ``veil_min_jump``, each in a direction within ``veil_angle_deg`` of the ray, and fewer than
   ``VEIL_DENSE_COUNT`` other points lie within ``VEIL_DENSITY_PITCHES`` pixel pitches of it in
   space (a surface seen edge-on, or the hidden faces of a cloud fused from several views, is
   dense; flying pixels, each at its own depth, are not). The ray-cast training views have no
   veil (``veil_angle_deg: null`` turns the test off);
6. the table points kept are the plane's inliers within ``table_radius`` of the object's foot
   (its centroid projected on the plane): 0.6 m, the half-size of the dataset builder's table
   slab, so the table patch matches what training views could see. A table that is no depth
   image's pixel lattice (voxel-downsampled, thinned, fused from several views) is replaced by
   the fitted plane sampled on one, where the capture saw table (``table_lattice``, function
   ``lattice_table``): the model reads the table's points, and their density falling off with
   distance, as in every training view;
7. sensor noise: the table points are projected onto the fitted plane (the training views'
   table is exactly flat), and each object point onto the plane of least squares through its
   ``smooth_neighbours`` nearest object points (one step of moving-least-squares smoothing;
   ``smooth_neighbours: 0`` keeps the points as measured); a point moves at most
   ``smooth_max_shift``;
8. resample like the dataset builder (``s2hgrasp.data.builder.sample_cloud``): without
   replacement when a set has enough points, else all of them plus repeats drawn with
   replacement; shuffle, so order reveals no label.

9. the view: every training view comes from a camera held upright (image up is world up) and
   aimed at the object. ``level_view`` (``s2hgrasp.scenes.cameras.level_view``) gives the
   rotation R to a virtual camera at the same place that looks at the object points' centroid
   with the table normal up in its image ("aim", the default), or that only turns about the
   optical axis until the normal points up ("roll"), or none ("none"). Seen from the same place
   the points are the same; only their frame differs, so the model samples in the levelled
   frame and the grasps are turned back (``generate_grasps(view_rotation=R)``). With
   ``centre_table`` on (function ``centre_table``) the table is the one the camera would have
   seen aimed at the object: a training camera aims at its object, so its table reaches as far
   on every side of it, and the model re-centres on the whole cloud's centroid. When the object
   lies off the middle of the image across it (left to right for an upright camera), the
   table points outside that window are dropped and its part the capture never saw is filled
   with points of the fitted plane (a flat table is what training views show there), but never
   beyond the image's far edge, where the capture may end with the table rather than with its
   field of view. A phone held in portrait, a tilted hand-held camera and an object near the
   edge of the image then reach the model as the views it was trained on. A turn under
   ``level_min_turn_deg`` (4°) is not applied: a camera aimed at its object's box centre, as
   every training camera is, has the visible points' centroid up to about that far off its
   axis (0.0–3.4° on the 85 captures of ``scripts/score_example.py --cameras
   example,far,low,high,vga``). R is computed, and the
   table window set, right after step 6; steps 7 and 8 then work on the result.

The cloud stays in the camera frame (R is returned beside it): the model re-centres internally
(docs/design.md). Everything random is seeded by ``seed``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from s2hgrasp.capture.errors import InputError
from s2hgrasp.capture.frames import rotate_points
from s2hgrasp.config import check_one_of
from s2hgrasp.scenes.cameras import LEVEL_VIEW_MODES, level_view, rotation_angle_deg

__all__ = [
    "PreparedScene",
    "PreprocessConfig",
    "PreprocessStats",
    "check_units",
    "fit_table_plane",
    "centre_table",
    "lattice_object",
    "lattice_table",
    "plane_distance",
    "prepare_scene",
    "resample",
    "smooth_points",
    "veil_mask",
]

OBJECT_SELECT_MODES = ("largest", "centre", "nearest")

# Step 6: a table whose points' nearest-neighbour distances in the image plane spread wider
# than this (90th over 10th percentile) is no depth image's pixel lattice (1.0 on every render
# and capture of scripts/score_example.py; 1.19 voxel-downsampled to 3 mm, 1.9 to 5 mm).
LATTICE_SPREAD = 1.1
# Step 6: the object's image-plane triangles kept for its lattice have no edge longer than this
# many times its points' median nearest-neighbour distance in space.
LATTICE_MAX_EDGE = 3.0
# ... unless more than this share of its points lie this far behind the nearest one in their
# image cell, of the points' median image spacing (at most 1.0 % of a single view's on the 17
# scenes of scripts/score_example.py voxel-downsampled to 5, 8 and 10 mm, a cup's inside the
# most; 4.4 % of the duck seen from two opposite sides and fused).
LATTICE_HIDDEN_SHARE = 0.025
LATTICE_HIDDEN_DEPTH = 0.02
LATTICE_MAX_RAYS = 200_000  # a lattice's rays at most (its pitch widened to fit)
LATTICE_MAX_POINTS = 20_000  # an object is triangulated from at most this many of its points

# Step 9: a capture whose object centroid lies within this share of the half-window of its
# image centre keeps its table as it is.
TABLE_WINDOW_SLACK = 0.1

# Step 5: a piece floating beside the object is joined to it only when nothing stands on the
# table within this distance (m) of the object's centroid (whatever obstacle_radius says).
NEIGHBOUR_RADIUS = 0.3
LABEL_TABLE = 0
LABEL_OBJECT = 1
PLANE_REFITS = 5  # least-squares refits of the RANSAC plane, at most
# Step 5: where DBSCAN at cluster_eps finds no object of min_object_points, it runs again at
# these multiples of cluster_eps, in turn, and the first that finds one is kept: a sparse cloud
# (a low-resolution sensor, or one voxel-downsampled before it reaches us) holds too few points
# within 1 cm for a cluster of 10 (a square grid of pitch s has 20 neighbours within about
# 2.5 s: a cloud voxel-downsampled to 1 cm needs about 2.5 cm). At a wider radius r the
# pieces joined to the object and the obstacles need (cluster_eps / r)² of their point counts.
CLUSTER_WIDER = (1.5, 2.0, 3.0)
# ... and the object min_object_points times the same share, but never fewer than this.
SPARSE_MIN_OBJECT_POINTS = 50
RANSAC_CHUNK = 128  # plane hypotheses scored at once
# A veil candidate with this many other points within this many pixel pitches (at its depth)
# lies on a surface: a face seen head-on has about 50 there, a flying pixel one or two.
VEIL_DENSITY_PITCHES = 4.0
VEIL_DENSE_COUNT = 8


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
    ransac_score_points: int = 4096  # each plane hypothesis is counted on this many points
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
    veil_angle_deg: float | None = 10.0  # None: keep flying pixels
    veil_min_jump: float = 0.01
    veil_neighbour_radius: float = 2.5  # in pixel pitches
    veil_neighbours: int = 24  # the 5 × 5 patch of pixels round a point
    smooth_neighbours: int = 16  # 0: object points as measured
    smooth_max_shift: float = 0.005
    flatten_table: bool = True
    table_lattice: bool = True  # step 6: a table that is no pixel lattice is sampled on one
    object_lattice: bool = True  # step 6: an object that is no pixel lattice is sampled on one
    object_select: str = "largest"  # "largest" | "centre" | "nearest" (step 5)
    level_view: str = "aim"  # "aim" | "roll" | "none" (step 9)
    # A levelled view turned less than this (degrees) from the capture's is not applied: a
    # camera aimed at its object's box centre, as every training camera is, has the visible
    # points' centroid up to about this far off its axis (3.4° at most on score_example.py's
    # 85 captures), so such a capture is one of theirs.
    level_min_turn_deg: float = 4.0
    centre_table: bool = True  # step 9: the table window left and right of the object alike
    # Step 5: the points of every other cluster of at least obstacle_min_points points that
    # stands on the table (its lowest point within obstacle_floor of it) and keeps
    # obstacle_gap from the object, within obstacle_radius (m) of the object's centroid, are
    # obstacles the grasp energy keeps the hand out of (radius 0: none); at most
    # obstacle_points of them, a seeded random subset.
    obstacle_radius: float = 0.3
    obstacle_min_points: int = 30
    obstacle_floor: float = 0.02
    obstacle_gap: float = 0.015
    obstacle_points: int = 1024
    # Step 5: clusters of at least fragment_min_points points that float above the table
    # (lowest point above obstacle_floor) within fragment_gap (m) of the object are joined to
    # it (0: never). Smaller pieces are left out: under a tenth of the model's object points,
    # they hardly change what it sees.
    fragment_gap: float = 0.03
    fragment_min_points: int = 100
    seed: int = 0

    def validate(self) -> None:
        """Raise ``ValueError`` for a setting outside its range."""
        if self.veil_angle_deg is not None and not 0.0 < self.veil_angle_deg < 90.0:
            raise ValueError(
                f"veil_angle_deg must be in (0, 90) or null, got {self.veil_angle_deg}"
            )
        if not self.veil_min_jump > 0.0:
            raise ValueError(f"veil_min_jump must be > 0, got {self.veil_min_jump}")
        if not self.veil_neighbour_radius >= 1.0:
            raise ValueError(
                f"veil_neighbour_radius must be >= 1 pixel pitch, got {self.veil_neighbour_radius}"
            )
        if self.veil_neighbours < 2:
            raise ValueError(f"veil_neighbours must be >= 2, got {self.veil_neighbours}")
        if self.smooth_neighbours != 0 and self.smooth_neighbours < 4:
            raise ValueError(f"smooth_neighbours must be 0 or >= 4, got {self.smooth_neighbours}")
        if not self.smooth_max_shift >= 0.0:
            raise ValueError(f"smooth_max_shift must be >= 0, got {self.smooth_max_shift}")
        if not 0.0 <= self.level_min_turn_deg < 180.0:
            raise ValueError(
                f"level_min_turn_deg must be in [0, 180), got {self.level_min_turn_deg}"
            )
        for name in ("obstacle_radius", "obstacle_floor", "obstacle_gap", "fragment_gap"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("obstacle_points", "obstacle_min_points", "fragment_min_points"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        check_one_of("object_select", self.object_select, OBJECT_SELECT_MODES)
        check_one_of("level_view", self.level_view, LEVEL_VIEW_MODES)


@dataclasses.dataclass(frozen=True)
class PreprocessStats:
    """Point counts after each step (for the output JSON and for debugging a capture)."""

    input_points: int
    finite_points: int
    in_range_points: int
    table_inliers: int
    above_table_points: int
    veil_points: int
    clusters: int
    object_points: int
    table_points_near_object: int
    table_points_filled: int = 0  # of those, points of the fitted plane (step 9)
    object_candidates: int = 1  # clusters of graspable size the object was picked from (step 5)
    obstacle_points: int = 0  # points of other clusters near the object (step 5), before the cap
    cluster_eps: float = 0.01  # the DBSCAN radius the object was found at (step 5), metres
    table_lattice_points: int = 0  # the table sampled on a pixel lattice (step 6), 0: as seen
    object_lattice_points: int = 0  # the object sampled on a pixel lattice (step 6), 0: as seen


@dataclasses.dataclass(frozen=True)
class PreparedScene:
    """The model's input and what it was cut from, camera frame, metres.

    points: (N, 3) float32, N = object_points + table_points, shuffled.
    labels: (N,) uint8, 1 object / 0 table (from the segmentation, for display only).
    table_plane: (4,) float64 (n, d) with n·x + d = 0, |n| = 1, n pointing to the camera side.
    object_cloud: (M, 3) float32, every point of the object cluster (after step 7's smoothing;
    ``points``' object points are drawn from it).
    table_cloud: (T, 3) float32, the table inliers within ``table_radius`` of the object (on the
    plane with ``flatten_table``).
    view_rotation: (3, 3) float64 R of step 9: the model samples in the levelled frame
    ``R @ x`` (``s2hgrasp.inference.generate_grasps(view_rotation=R)``, which turns the grasps
    back).
    obstacle_cloud: (P, 3) float32, points of the other things on the table near the object
    (step 5; ``obstacle_radius``), as measured; the grasp energy keeps hands out of them.
    """

    points: np.ndarray
    labels: np.ndarray
    table_plane: np.ndarray
    object_cloud: np.ndarray
    table_cloud: np.ndarray
    stats: PreprocessStats
    view_rotation: np.ndarray = dataclasses.field(default_factory=lambda: np.eye(3))
    obstacle_cloud: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((0, 3), dtype=np.float32)
    )

    def heights(self, points: np.ndarray) -> np.ndarray:
        """(K, 3) points -> (K,) signed distance above the table plane."""
        return plane_distance(points, self.table_plane)


def plane_distance(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N, 3) points -> (N,) float64 signed distance n·x + d to a (4,) plane.

    Elementwise rather than a BLAS product, whose threaded sums can differ in the last bit from
    run to run: the same capture then always gives the same plane, inliers and points.
    """
    p = np.asarray(points, dtype=np.float64)
    plane = np.asarray(plane, dtype=np.float64)
    return p[:, 0] * plane[0] + p[:, 1] * plane[1] + p[:, 2] * plane[2] + plane[3]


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


def _ransac_plane(
    points: np.ndarray, *, config: PreprocessConfig, rng: np.random.Generator
) -> np.ndarray:
    """The (4,) plane through three of ``points`` with the most inliers among a seeded sample of
    ``ransac_score_points`` of them, over ``ransac_iterations`` seeded triples (NaN if every
    triple is degenerate). Plain numpy, elementwise: the same cloud and seed give the same plane
    on every run and machine thread count, which open3d's threaded ``segment_plane`` does not."""
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    score = p[rng.choice(n, size=min(n, config.ransac_score_points), replace=False)]
    triples = p[rng.integers(0, n, size=(config.ransac_iterations, 3))]  # (I, 3, 3)
    normal = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    size = np.linalg.norm(normal, axis=1)
    good = size > 1e-12
    if not good.any():
        return np.full(4, np.nan)
    normal = normal[good] / size[good, None]
    offset = -(normal * triples[good, 0]).sum(axis=1)
    counts = np.empty(len(normal), dtype=np.int64)
    for lo in range(0, len(normal), RANSAC_CHUNK):
        nrm, off = normal[lo : lo + RANSAC_CHUNK], offset[lo : lo + RANSAC_CHUNK]
        dist = (
            score[None, :, 0] * nrm[:, None, 0]
            + score[None, :, 1] * nrm[:, None, 1]
            + score[None, :, 2] * nrm[:, None, 2]
            + off[:, None]
        )
        counts[lo : lo + RANSAC_CHUNK] = (np.abs(dist) < config.ransac_threshold).sum(axis=1)
    best = int(np.argmax(counts))  # the first of equal counts
    return np.concatenate([normal[best], [offset[best]]])


def fit_table_plane(
    points: np.ndarray, *, config: PreprocessConfig
) -> tuple[np.ndarray, np.ndarray]:
    """RANSAC plane of an (N, 3) cloud: ((4,) plane, (N,) bool inlier mask), normal to camera.

    Raises ``InputError`` when no plane qualifies as a table (see the module docstring).
    """
    n = len(points)
    rng = np.random.default_rng(config.seed)
    if n < 3:
        raise InputError(f"no table plane found: only {n} points")
    plane = _ransac_plane(points, config=config, rng=rng)
    norm = np.linalg.norm(plane[:3])
    if not np.isfinite(plane).all() or norm < 1e-9:
        raise InputError("no table plane found (RANSAC returned no plane)")
    plane = plane / norm
    inliers = np.abs(plane_distance(points, plane)) < config.ransac_threshold
    # Least-squares refits (the normal: the direction of least spread of the inliers) until the
    # inliers stop changing.
    for _ in range(PLANE_REFITS):
        if inliers.sum() < 3:
            break
        on = points[inliers].astype(np.float64)
        centre = on.mean(axis=0)
        spread = np.einsum("ni,nj->ij", on - centre, on - centre)  # no BLAS: same bits each run
        normal = np.linalg.eigh(spread)[1][:, 0]
        plane = np.concatenate([normal, [-(normal * centre).sum()]])
        refit = np.abs(plane_distance(points, plane)) < config.ransac_threshold
        settled = np.array_equal(refit, inliers)
        inliers = refit
        if settled:
            break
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
            f"camera (a table lies at least {config.min_camera_height * 100:.0f} cm below it); "
            "a cloud in a world frame with the table through its origin? pass the camera's "
            "--extrinsic (world -> camera)"
        )
    return plane, inliers


def _segment(
    above: np.ndarray, heights: np.ndarray, *, config: PreprocessConfig, eps: float
) -> tuple[np.ndarray, int, int, np.ndarray] | str:
    """Step 5 at one DBSCAN radius ``eps`` on the above-table points (``heights`` above the
    plane): (object indices into ``above``, with the joined pieces; #clusters; #clusters of
    graspable size; obstacle indices), or why there is no object (a message)."""
    if eps > config.cluster_eps:
        # A cloud sparse enough for a wider radius holds fewer points per piece, by about the
        # square of the radii's ratio: the object, its pieces and the obstacles are counted at
        # that density.
        density = (config.cluster_eps / eps) ** 2
        config = dataclasses.replace(
            config,
            fragment_min_points=max(1, round(config.fragment_min_points * density)),
            obstacle_min_points=max(1, round(config.obstacle_min_points * density)),
            min_object_points=max(
                min(config.min_object_points, SPARSE_MIN_OBJECT_POINTS),
                round(config.min_object_points * density),
            ),
        )
    members, n_clusters, n_candidates, other = _object_cluster(above, config=config, eps=eps)
    if len(members) == 0:
        return (
            f"no object above the table: {len(above)} points above the plane form no cluster "
            f"of graspable size (DBSCAN eps {eps:.3g} m, min {config.cluster_min_points} points)"
        )
    clusters = _other_clusters(above, other, above[members], heights)
    middle = above[members].astype(np.float64).mean(axis=0)
    kept_out = _standing(
        above, clusters, middle, config=config,
        radius=config.obstacle_radius, gap=config.obstacle_gap,
    )  # fmt: skip
    neighbours = _standing(above, clusters, middle, config=config, radius=NEIGHBOUR_RADIUS, gap=0.0)
    if config.fragment_gap > 0 and len(neighbours) == 0:
        # With nothing else standing near it, a piece floating beside the object is part of
        # it; with neighbours about it may be one of them seen over the object, so not then.
        pieces = _fragments(clusters, config=config)
        members = np.concatenate([members, *(c.members for c in pieces)])
        # A piece joined to the object is no other object to choose from.
        n_candidates -= sum(
            len(c.members) >= config.min_object_points and _narrow(above, c.members, config=config)
            for c in pieces
        )
    if len(members) < config.min_object_points:
        return (
            f"too few object points: the object above the table has {len(members)} points, "
            f"need at least {config.min_object_points}"
        )
    return members, n_clusters, n_candidates, kept_out


def _narrow(points: np.ndarray, members: np.ndarray, *, config: PreprocessConfig) -> bool:
    """Whether the cluster ``points[members]`` is no wider than an object
    (``max_object_extent``; a wall or a person is)."""
    return bool(np.ptp(points[members], axis=0).max() <= config.max_object_extent)


def _object_cluster(
    points: np.ndarray, *, config: PreprocessConfig, eps: float
) -> tuple[np.ndarray, int, int, np.ndarray]:
    """The DBSCAN cluster ``config.object_select`` picks among those of graspable size (step 5):
    ((M,) indices into ``points``, #clusters, #clusters of graspable size and point count,
    (P,) DBSCAN labels of ``points`` with the object's and the noise's -1). eps: the DBSCAN
    radius (metres)."""
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    labels = np.asarray(cloud.cluster_dbscan(eps=eps, min_points=config.cluster_min_points))
    ids, counts = np.unique(labels[labels >= 0], return_counts=True)
    narrow = []  # clusters no wider than an object, largest first
    for k in np.argsort(-counts, kind="stable"):
        members = np.flatnonzero(labels == ids[k])
        if _narrow(points, members, config=config):
            narrow.append(members)
    if not narrow:
        return np.zeros(0, dtype=np.int64), len(ids), 0, np.full(len(points), -1)
    candidates = [m for m in narrow if len(m) >= config.min_object_points]
    if config.object_select == "largest" or not candidates:
        chosen = narrow[0]
    else:
        centres = np.stack([points[m].astype(np.float64).mean(axis=0) for m in candidates])
        if config.object_select == "centre":
            score = np.hypot(centres[:, 0], centres[:, 1]) / centres[:, 2]  # tangent off the axis
        else:  # "nearest"
            score = np.sqrt((centres**2).sum(axis=1))
        chosen = candidates[int(np.argmin(score))]
    others = labels.copy()
    others[chosen] = -1
    return chosen, len(ids), len(candidates), others


@dataclasses.dataclass(frozen=True)
class _Cluster:
    """One DBSCAN cluster other than the object (step 5): its point indices, its lowest
    height above the table and the least distance of its points to the object's (m)."""

    members: np.ndarray
    bottom: float
    gap: float


def _other_clusters(
    points: np.ndarray, labels: np.ndarray, obj: np.ndarray, heights: np.ndarray
) -> list[_Cluster]:
    """The clusters ``labels`` marks (-1: none), measured against the object's points ``obj``
    once, for the obstacle, neighbour and piece rules (:func:`_standing`, :func:`_fragments`)."""
    from scipy.spatial import cKDTree

    ids = np.unique(labels[labels >= 0])
    if len(ids) == 0:
        return []
    tree = cKDTree(obj.astype(np.float64))
    out = []
    for k in ids:
        members = np.flatnonzero(labels == k)
        gap = float(tree.query(points[members].astype(np.float64))[0].min())
        out.append(_Cluster(members, float(heights[members].min()), gap))
    return out


def _fragments(clusters: list[_Cluster], *, config) -> list[_Cluster]:
    """The clusters of at least ``fragment_min_points`` points that float above the table
    (lowest point more than ``obstacle_floor`` up) within ``fragment_gap`` of the object:
    pieces of the object that DBSCAN split off across an occlusion gap."""
    return [
        c
        for c in clusters
        if len(c.members) >= config.fragment_min_points
        and c.bottom > config.obstacle_floor  # one standing on the table is a thing of its own
        and c.gap < config.fragment_gap
    ]


def _standing(
    points: np.ndarray,
    clusters: list[_Cluster],
    centre: np.ndarray,
    *,
    config,
    radius: float,
    gap: float,
) -> np.ndarray:
    """The obstacles of step 5 (and, with ``gap`` 0, the neighbours): the points, within
    ``radius`` of the object's centroid ``centre``, of the clusters of at least
    ``obstacle_min_points`` points that stand on the table (lowest point within
    ``obstacle_floor`` of it) and keep ``gap`` from the object. A piece of the object itself
    that DBSCAN split off across an occlusion gap (a mug's handle, the far rim seen through its
    opening, a head above the body) floats above the table or lies close to the object, and
    is left out."""
    keep = np.zeros(len(points), dtype=bool)
    if radius <= 0:
        return np.flatnonzero(keep)
    for c in clusters:
        if (
            len(c.members) >= config.obstacle_min_points  # else stray pixels, not a thing
            and c.bottom <= config.obstacle_floor
            and c.gap >= gap
        ):
            keep[c.members] = True
    keep &= np.linalg.norm(points - centre, axis=1) <= radius
    return np.flatnonzero(keep)


def veil_mask(points: np.ndarray, query: np.ndarray, *, config: PreprocessConfig) -> np.ndarray:
    """(Q,) bool: which ``query`` rows (indices into ``points``) are veil points (step 5).

    points: (N, 3) camera-frame points of one view (z > 0), the neighbours' pool.
    """
    from scipy.spatial import cKDTree

    query = np.asarray(query, dtype=np.int64)
    if config.veil_angle_deg is None or len(query) == 0 or len(points) <= config.veil_neighbours:
        return np.zeros(len(query), dtype=bool)
    p = np.asarray(points, dtype=np.float64)
    image = p[:, :2] / p[:, 2:3]  # the pinhole image plane at unit focal length
    tree = cKDTree(image)
    pitch = float(np.median(image_spacings(image, seed=config.seed, tree=tree)))
    dist, idx = tree.query(image[query], k=config.veil_neighbours + 1)
    dist, idx = dist[:, 1:], idx[:, 1:]  # drop the point itself
    found = np.isfinite(dist) & (dist <= config.veil_neighbour_radius * max(pitch, 1e-12))
    idx = np.where(found, idx, 0)
    ray = p[query] / np.linalg.norm(p[query], axis=1, keepdims=True)
    step = p[idx] - p[query][:, None, :]  # (Q, k, 3)
    along = np.einsum("qkc,qc->qk", step, ray)
    length = np.linalg.norm(step, axis=2)
    steep = np.abs(along) >= np.cos(np.radians(config.veil_angle_deg)) * length
    jump = found & steep & (np.abs(along) > config.veil_min_jump)
    between = (jump & (along < 0)).any(axis=1) & (jump & (along > 0)).any(axis=1)
    # A surface seen edge-on or hidden behind another (a fused cloud's back faces) is dense
    # in space; flying pixels, each at its own depth between the two surfaces, are not.
    # The ball of radius r round a point at depth z lies within (sqrt 2 + |u| + |v|) r / (z - r)
    # of its image point (u, v), so the image tree's neighbours hold every point of the ball.
    for c in np.flatnonzero(between):
        at, u = p[query[c]], image[query[c]]
        radius = VEIL_DENSITY_PITCHES * pitch * at[2]
        reach = (np.sqrt(2.0) + np.abs(u).sum()) * radius / (at[2] - radius)
        ring = np.asarray(tree.query_ball_point(u, r=reach), dtype=np.int64)
        near = int((np.linalg.norm(p[ring] - at, axis=1) <= radius).sum()) - 1
        between[c] = near < VEIL_DENSE_COUNT
    return between


def smooth_points(points: np.ndarray, *, config: PreprocessConfig) -> np.ndarray:
    """(M, 3) points, each projected onto the least-squares plane of its
    ``config.smooth_neighbours`` nearest points (itself included), moved at most
    ``config.smooth_max_shift``; returned as given when smoothing is off or M is too small."""
    from scipy.spatial import cKDTree

    k = config.smooth_neighbours
    p = np.asarray(points, dtype=np.float64)
    if k == 0 or len(p) < k:
        return np.asarray(points)
    _, idx = cKDTree(p).query(p, k=k)
    nb = p[idx]  # (M, k, 3)
    centre = nb.mean(axis=1)
    cov = np.einsum("mki,mkj->mij", nb - centre[:, None], nb - centre[:, None])
    normal = np.linalg.eigh(cov)[1][:, :, 0]  # the direction of least spread
    offset = np.einsum("mc,mc->m", p - centre, normal)
    shift = -offset[:, None] * normal
    size = np.linalg.norm(shift, axis=1, keepdims=True)
    cap = config.smooth_max_shift
    shift = np.where(size > cap, shift * (cap / np.maximum(size, 1e-12)), shift)
    return (p + shift).astype(np.asarray(points).dtype)


def _turn_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) the shortest rotation taking the direction ``a`` onto ``b`` (neither zero, not
    opposite)."""
    a = np.asarray(a, dtype=np.float64) / np.linalg.norm(a)
    b = np.asarray(b, dtype=np.float64) / np.linalg.norm(b)
    v, cos = np.cross(a, b), float(a @ b)
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + cos)


def lattice_table(table: np.ndarray, *, plane: np.ndarray, seed: int = 0) -> tuple[np.ndarray, int]:
    """The table as a depth camera at the capture's place would sample it (step 6): ((T', 3)
    points, T' — or 0 when the table is returned as it is).

    A depth image's points lie on its pixels' rays, a lattice in the image plane (x / z,
    y / z): every point's nearest neighbour there is one pixel pitch away, and on the table the
    points thin out with distance as every training view's do. A cloud voxel-downsampled,
    randomly thinned or fused from several views has no such lattice (its table points lie
    about evenly on the table), and the model, which reads the table's points, places its
    hands worse on it. When the 90th percentile of the table points' nearest-neighbour
    distances in the image plane exceeds ``LATTICE_SPREAD`` times the 10th (a depth image: 1.0),
    the table is replaced by the fitted plane's points on the rays of a lattice of half the
    median of those distances, kept where a table point lies within that median in the image
    plane (the part of the table the capture saw: not under the object, nor in its shadow)."""
    from scipy.spatial import cKDTree

    t = np.asarray(table, dtype=np.float64)
    image = t[:, :2] / t[:, 2:3]
    spacing = _lattice_spacing(image, seed)
    if spacing is None:
        return table, 0
    rays = _lattice_rays(image.min(axis=0), image.max(axis=0), 0.5 * spacing)
    near = np.isfinite(cKDTree(image).query(rays[:, :2], distance_upper_bound=spacing)[0])
    rays = rays[near]
    n = np.asarray(plane[:3], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = -float(plane[3]) / (rays @ n)
    rays, depth = rays[depth > 0], depth[depth > 0]
    return (rays * depth[:, None]).astype(np.asarray(table).dtype), len(rays)


def image_spacings(image: np.ndarray, *, seed: int, tree=None) -> np.ndarray:
    """(≤ 4096,) image-plane distances from a seeded subset of these (P, 2) image points (x / z,
    y / z) to their nearest other point: a depth image's pixel pitch, everywhere the same on a
    pixel lattice. tree: a ``cKDTree`` of ``image`` already built, or None."""
    from scipy.spatial import cKDTree

    probe = np.random.default_rng(seed).choice(
        len(image), size=min(len(image), 4096), replace=False
    )
    tree = cKDTree(image) if tree is None else tree
    return tree.query(image[probe], k=2)[0][:, 1]


def _lattice_spacing(image: np.ndarray, seed: int) -> float | None:
    """The median nearest-neighbour distance of these image-plane points, or None when they lie
    on a pixel lattice (the 90th percentile of those distances within ``LATTICE_SPREAD`` times
    the 10th; measured on at most 4096 seeded points, repeated points left out) or are too few
    to say."""
    d = image_spacings(image, seed=seed)
    d = d[d > 0]  # a point given twice is no finer lattice
    if len(d) < 2:
        return None
    low, high = np.percentile(d, [10, 90])
    return None if high <= LATTICE_SPREAD * low else float(np.median(d))


def _lattice_rays(lo: np.ndarray, hi: np.ndarray, pitch: float) -> np.ndarray:
    """(R, 3) rays (u, v, 1) of an image-plane lattice of ``pitch`` over the box lo..hi, the
    pitch widened where needed to keep R within ``LATTICE_MAX_RAYS``."""
    pitch = max(pitch, float(np.sqrt(np.prod(hi - lo) / LATTICE_MAX_RAYS)))
    uu, vv = np.meshgrid(
        np.arange(lo[0], hi[0] + 0.5 * pitch, pitch), np.arange(lo[1], hi[1] + 0.5 * pitch, pitch)
    )
    return np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)


def _hidden_share(p: np.ndarray, image: np.ndarray, *, cell: float) -> float:
    """The share of these points that lie more than ``LATTICE_HIDDEN_DEPTH`` behind the
    nearest point of their image-plane cell (of side ``cell``): what one camera could not
    have seen."""
    ij = np.floor(image / cell).astype(np.int64)
    _, key = np.unique(ij, axis=0, return_inverse=True)
    key = key.ravel()
    nearest = np.full(int(key.max()) + 1, np.inf)
    np.minimum.at(nearest, key, p[:, 2])
    return float(np.mean(p[:, 2] > nearest[key] + LATTICE_HIDDEN_DEPTH))


def lattice_object(points: np.ndarray, *, seed: int = 0) -> tuple[np.ndarray, int]:
    """The object's points as a depth camera at the capture's place would sample its surface
    (step 6): ((M', 3) points, M' — or 0 when they are returned as they are, a pixel lattice
    already, see :func:`lattice_table`).

    The points are triangulated in the image plane (Delaunay on x / z, y / z), which for one
    view is a surface; triangles with an edge longer than ``LATTICE_MAX_EDGE`` times the
    points' median nearest-neighbour distance in space (across the outline, a hole or a depth
    jump) are dropped, and the rays of a lattice of half the points' median image-plane spacing
    that fall in a kept triangle get the depth of its plane (1 / z is linear across the image
    of a plane). A voxel-downsampled object then has a camera's density: more points on the
    faces turned to the camera, fewer on those seen at a slant. A cloud that shows surfaces one
    camera could not see (more than ``LATTICE_HIDDEN_SHARE`` of its points over
    ``LATTICE_HIDDEN_DEPTH`` behind the nearest point of their image cell, a square of that
    spacing: fused from several views) is returned as it is."""
    from scipy.spatial import Delaunay, cKDTree

    p = np.asarray(points, dtype=np.float64)
    if len(p) < 4:
        return points, 0
    image = p[:, :2] / p[:, 2:3]
    spacing = _lattice_spacing(image, seed)
    if spacing is None:
        return points, 0
    if _hidden_share(p, image, cell=spacing) > LATTICE_HIDDEN_SHARE:
        return points, 0  # surfaces hidden from the camera: a cloud fused from several views
    if len(p) > LATTICE_MAX_POINTS:  # a dense cloud: a seeded subset describes its surface
        keep = np.random.default_rng(seed).choice(len(p), size=LATTICE_MAX_POINTS, replace=False)
        p, image = p[keep], image[keep]
        spacing = _lattice_spacing(image, seed) or spacing
    tri = Delaunay(image)
    corners = p[tri.simplices]  # (T, 3, 3)
    edges = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    reach = float(np.median(cKDTree(p).query(p, k=2)[0][:, 1]))
    good = edges <= LATTICE_MAX_EDGE * reach
    rays = _lattice_rays(image.min(axis=0), image.max(axis=0), 0.5 * spacing)
    which = tri.find_simplex(rays[:, :2])
    inside = which >= 0
    inside[inside] = good[which[inside]]
    rays, which = rays[inside], which[inside]
    if len(rays) < len(p):  # a cloud the triangulation cannot cover: keep it as it is
        return points, 0
    T = tri.transform[which]  # barycentric coordinates of each ray in its triangle
    b = np.einsum("rij,rj->ri", T[:, :2], rays[:, :2] - T[:, 2])
    bary = np.concatenate([b, 1.0 - b.sum(axis=1, keepdims=True)], axis=1)
    inverse_depth = (bary * (1.0 / p[tri.simplices[which], 2])).sum(axis=1)
    return (rays / inverse_depth[:, None]).astype(np.asarray(points).dtype), len(rays)


def centre_table(
    table: np.ndarray,
    *,
    plane: np.ndarray,
    centre: np.ndarray,
    seen: np.ndarray,
    radius: float,
    slack: float = TABLE_WINDOW_SLACK,
) -> tuple[np.ndarray, int]:
    """The table points the capture's camera would have seen aimed at the object (step 9):
    ((T', 3) capture frame, how many of them, the last ones, were filled in).

    A training camera aims at its object, so its table reaches as far left as right of the
    object in the image; a capture with the object off to one side sees more table on the
    other, and the model, which re-centres on the whole cloud's centroid, then finds the object
    5–9 cm off where a training view puts it. The camera turned (about its centre, so it sees
    the same points) until the object's centroid lies at its image centre keeps the capture's
    field of view, whose sides are ``seen`` = (u_min, u_max, v_min, v_max), the bounds of x / z
    and y / z of the capture's points: the table points inside that window are kept, and the
    window's rays that the capture never saw are filled with points of the fitted plane, at the
    capture's own angular pitch, within ``radius`` of the object's foot, so the window has the
    density of one view (a flat table is what training views show there). Only the sides
    across the image (the axis less aligned with the table's up direction: x for an upright
    camera, y in portrait) and the near side are sure to be the field of view's: toward the
    table's far side the capture may end where the table or the sensor's range does, so no ray
    beyond the far side is filled, and whether the object is off the middle is judged across
    only: a capture whose object centroid lies within ``slack`` (10 %) of the half-width of the
    middle, across, is returned as it is.
    The arithmetic is elementwise, so the same capture gives the same points, bit for bit.
    """

    table = np.asarray(table)
    c = np.asarray(centre, dtype=np.float64)
    seen = np.asarray(seen, dtype=np.float64)
    n = np.asarray(plane[:3], dtype=np.float64)
    # Across the image (the axis less aligned with the table's up direction, x for an upright
    # camera) the capture's bounds are its field of view; toward the table's far side (up in
    # the image) the capture may end where the table or the sensor's range does instead.
    k = 0 if abs(n[0]) < abs(n[1]) else 1
    j = 1 - k
    here = c / c[2]
    mid = np.array([0.5 * (seen[0] + seen[1]), 0.5 * (seen[2] + seen[3])])
    half = np.array([0.5 * (seen[1] - seen[0]), 0.5 * (seen[3] - seen[2])])
    if abs(here[k] - mid[k]) <= slack * half[k]:
        return table, 0
    A = _turn_onto(c, np.append(mid, 1.0))  # the camera aimed at the object: x_aimed = A @ x
    aimed = rotate_points(table, A)
    slope = aimed[:, :2] / aimed[:, 2:3]
    inside = np.all(np.abs(slope - mid) <= half, axis=1) & (aimed[:, 2] > 0)
    image = table[:, :2].astype(np.float64) / table[:, 2:3]
    pitch = max(float(np.median(image_spacings(image, seed=0))), 1e-4)
    uu, vv = np.meshgrid(
        mid[0] + np.arange(-half[0], half[0] + 0.5 * pitch, pitch),
        mid[1] + np.arange(-half[1], half[1] + 0.5 * pitch, pitch),
    )
    rays = rotate_points(np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1), A.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        ray_slope = rays[:, :2] / rays[:, 2:3]
        t = -float(plane[3]) / (rays * n).sum(axis=1)
    lo, hi = seen[[0, 2]], seen[[1, 3]]
    unseen = (ray_slope[:, k] < lo[k]) | (ray_slope[:, k] > hi[k])
    unseen |= (ray_slope[:, j] > hi[j]) if n[j] < 0 else (ray_slope[:, j] < lo[j])  # near side
    beyond_far = (ray_slope[:, j] < lo[j]) if n[j] < 0 else (ray_slope[:, j] > hi[j])
    ok = (rays[:, 2] > 0) & unseen & ~beyond_far & np.isfinite(t) & (t > 0)
    filled = rays[ok] * t[ok, None]
    foot = c - (c @ n + float(plane[3])) * n
    filled = filled[np.linalg.norm(filled - foot, axis=1) <= radius]
    # Nor farther along the table, away from the camera, than the table it saw: there the
    # table (or the sensor's range) may end, on the filled side too.
    away = c - (c @ n) * n  # the horizontal direction from the camera to the object
    away /= np.linalg.norm(away)
    reach = float((table[inside].astype(np.float64) * away).sum(axis=1).max())
    filled = filled[(filled * away).sum(axis=1) <= reach]
    out = np.concatenate([table[inside].astype(np.float64), filled]).astype(table.dtype)
    return out, len(filled)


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
    config.validate()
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
    behind = float((points[:, 2] < 0).mean())
    points = points[keep]
    if len(points) == 0:
        hint = ""
        if behind > 0.5:  # a camera looking along -z: OpenGL axes
            hint = (
                f"; {100 * behind:.0f}% of the points have z < 0: in OpenGL camera axes "
                "(y up, looking along -z)? pass --axes opengl"
            )
        raise InputError(
            f"no point lies in front of the camera between {config.min_distance} m and "
            f"{config.max_distance} m ({n_finite} finite points){hint}"
        )
    plane, inliers = fit_table_plane(points, config=config)
    heights = plane_distance(points, plane)
    above_mask = (heights > config.object_min_height) & (heights < config.object_max_height)
    above_index = np.flatnonzero(above_mask)
    if len(above_index) == 0:
        raise InputError(
            f"no object above the table: no point lies {config.object_min_height * 100:.1f}–"
            f"{config.object_max_height * 100:.0f} cm above the plane"
        )
    veil = veil_mask(points, above_index, config=config)
    above = points[above_index[~veil]]
    if len(above) == 0:
        raise InputError(
            f"no object above the table: all {len(above_index)} points above the plane hang "
            f"along the camera's rays (flying pixels; preprocess.veil_angle_deg=null keeps them)"
        )
    radii = [config.cluster_eps, *(f * config.cluster_eps for f in CLUSTER_WIDER)]
    failures = []
    for eps in radii:
        found = _segment(above, heights[above_index[~veil]], config=config, eps=eps)
        if isinstance(found, str):
            failures.append(found)
            continue
        members, n_clusters, n_candidates, kept_out = found
        break
    else:  # why at the capture's own radius, then why at the widest
        raise InputError(
            f"{failures[0]}; as a sparse cloud, at DBSCAN eps up to {radii[-1]:.3g} m: "
            f"{failures[-1]}"
        )
    obj = above[members]
    centre = obj.mean(axis=0).astype(np.float64)
    foot = centre - (centre @ plane[:3] + plane[3]) * plane[:3]
    obstacles = above[kept_out]
    n_obstacles = len(obstacles)
    table = points[inliers]
    table = table[np.linalg.norm(table - foot, axis=1) <= config.table_radius]
    lattice = 0
    if config.table_lattice and len(table) >= config.min_table_points:
        table, lattice = lattice_table(table, plane=plane, seed=config.seed)
    object_lattice = 0
    if config.object_lattice:
        obj, object_lattice = lattice_object(obj, seed=config.seed)
    view_rotation = level_view(target=centre, table_plane=plane, mode=config.level_view)
    if rotation_angle_deg(view_rotation) < config.level_min_turn_deg:
        view_rotation = np.eye(3)  # a training camera's view already
    filled = 0
    if config.centre_table and len(table):
        slopes = points[:, :2].astype(np.float64) / points[:, 2:3]  # the capture's image bounds
        seen = np.array([*slopes.min(axis=0), *slopes.max(axis=0)])[[0, 2, 1, 3]]
        table, filled = centre_table(
            table, plane=plane, centre=centre, seen=seen, radius=config.table_radius
        )
    if len(table) < config.min_table_points:
        raise InputError(
            f"too few table points near the object: {len(table)} within "
            f"{config.table_radius} m, need at least {config.min_table_points}"
        )
    obj = smooth_points(obj, config=config)  # float32 in, float32 out
    if config.flatten_table:
        flat = table.astype(np.float64)
        table = (flat - plane_distance(flat, plane)[:, None] * plane[:3]).astype(np.float32)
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
    if n_obstacles > config.obstacle_points:
        obstacles = obstacles[
            np.sort(rng.choice(n_obstacles, config.obstacle_points, replace=False))
        ]
    stats = PreprocessStats(
        input_points=n_input,
        finite_points=n_finite,
        in_range_points=len(points),
        table_inliers=int(inliers.sum()),
        above_table_points=len(above_index),
        veil_points=int(veil.sum()),
        clusters=n_clusters,
        object_candidates=n_candidates,
        object_points=len(obj),
        table_points_near_object=len(table),
        table_points_filled=filled,
        obstacle_points=n_obstacles,
        cluster_eps=eps,
        table_lattice_points=lattice,
        object_lattice_points=object_lattice,
    )
    return PreparedScene(
        points=chosen[order].astype(np.float32),
        labels=labels[order],
        table_plane=plane,
        object_cloud=obj.astype(np.float32),
        table_cloud=table.astype(np.float32),
        stats=stats,
        view_rotation=view_rotation,
        obstacle_cloud=obstacles.astype(np.float32),
    )
