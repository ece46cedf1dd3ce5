"""Camera rings around a settled object and the pinhole depth-camera model (S2HGD, paper §4).

The paper places 36 cameras in three concentric rings of 12, at heights 0.25 m, 0.45 m and
0.65 m above the table top, 30° apart, all looking at the object. It does not give the ring
radius; we use a horizontal radius of 0.40 m from the object's vertical axis (documented default
of ``CameraConfig.radius``), which keeps every camera 0.47–0.76 m from the object: inside the
working range of a structured-light / active-stereo sensor and close enough that a 10 cm object
covers several thousand pixels at 640×480.

Real captures come from anywhere: ``random_cameras`` places each camera at its own seeded
distance and elevation instead (``CameraConfig.distance_range``), the same count and ring
layout, so a dataset can cover the cameras users hold, not only the paper's three rings.

Intrinsics default to a common VGA depth sensor: 640×480 with a 60° horizontal field of view
(fx = fy ≈ 554.3 px, principal point at the image centre), the figures of e.g. an Orbbec Astra.

Every training view comes from a camera held upright (image up is world up) and aimed at the
object; a user's camera may be turned about its axis (a phone in portrait) or aimed past the
object. ``level_view`` gives the rotation to a virtual camera at the same place that is held and
aimed like the training cameras. It sees exactly the same points (visibility depends only on
where a camera stands), so a capture can be sampled in that frame and the grasps turned back.

Frames (docs/design.md): world z up with the table top at z = 0; cameras are OpenCV (x right,
y down, z forward). ``extrinsic`` maps world to camera: ``x_cam = E[:3, :3] @ x_world + E[:3, 3]``.
Pixel (u, v) has its centre at integer coordinates (OpenCV convention).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "CameraIntrinsics",
    "CameraRig",
    "camera_rings",
    "level_view",
    "look_at",
    "rotation_angle_deg",
    "random_cameras",
    "viewpoint",
]


@dataclasses.dataclass(frozen=True)
class CameraIntrinsics:
    """A pinhole camera: image size in pixels and the 3×3 matrix K."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fov(cls, *, width: int, height: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre, horizontal FoV ``hfov_deg``."""
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got {width}x{height}")
        if not 0.0 < hfov_deg < 180.0:
            raise ValueError(f"hfov_deg must lie in (0, 180), got {hfov_deg}")
        f = 0.5 * width / math.tan(0.5 * math.radians(hfov_deg))
        return cls(
            width=width, height=height, fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0
        )

    @property
    def K(self) -> np.ndarray:  # noqa: N802 - the standard symbol
        """(3, 3) float64 intrinsic matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclasses.dataclass(frozen=True)
class CameraRig:
    """The cameras of one scene.

    extrinsics: (C, 4, 4) float64, world → camera (OpenCV axes).
    positions: (C, 3) float64, camera centres in the world frame, metres.
    ring: (C,) int, which ring (0 = lowest) each camera belongs to.
    heights: (C,) float64, camera height above the table top, metres.
    """

    extrinsics: np.ndarray
    positions: np.ndarray
    ring: np.ndarray
    heights: np.ndarray

    def __len__(self) -> int:
        return len(self.extrinsics)


def look_at(*, eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """World → camera (4, 4) for an OpenCV camera at ``eye`` looking at ``target``.

    eye, target: (3,) world-frame metres. ``up`` (default world +z) maps to image "up" (−y).
    """
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64)
    forward = target - eye
    norm = np.linalg.norm(forward)
    if norm < 1e-9:
        raise ValueError("look_at: eye and target coincide")
    z = forward / norm
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to the up vector")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)  # points down in the image for up = +z
    rot = np.stack([x, y, z])  # rows: camera axes in world coordinates
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = -rot @ eye
    return out


LEVEL_VIEW_MODES = ("aim", "roll", "none")


def level_view(*, target: np.ndarray, table_plane: np.ndarray, mode: str = "aim") -> np.ndarray:
    """The (3, 3) rotation R from a camera's frame to that of a camera at the same place held
    upright: ``x_level = R @ x_camera``.

    target: (3,) camera-frame point the levelled camera looks at (the object points' centroid).
    table_plane: (4,) n·x + d = 0 in the camera frame with n up (need not be unit).
    mode: "aim": the levelled camera looks at ``target`` with n up in its image (like
    ``look_at``); "roll": it keeps the optical axis and only turns about it until n points up
    in the image; "none": the identity. When the axis it would keep or aim along is within 1°
    of n (a camera looking straight down at the object), "up in the image" is not defined and
    R is the identity.
    """
    if mode not in LEVEL_VIEW_MODES:
        raise ValueError(f"level_view: mode must be one of {LEVEL_VIEW_MODES}, got {mode!r}")
    normal = np.asarray(table_plane, dtype=np.float64)[:3]
    norm = float(np.linalg.norm(normal))
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"level_view: table_plane has no normal: {table_plane}")
    normal = normal / norm
    if mode == "none":
        return np.eye(3)
    if mode == "roll":
        axis = np.array([0.0, 0.0, 1.0])
    else:
        target = np.asarray(target, dtype=np.float64)
        dist = float(np.linalg.norm(target))
        if not np.isfinite(dist) or dist == 0.0:
            raise ValueError(f"level_view: target must be a finite point off the camera: {target}")
        axis = target / dist
    if np.linalg.norm(np.cross(axis, normal)) < math.sin(math.radians(1.0)):
        return np.eye(3)
    return look_at(eye=np.zeros(3), target=axis, up=normal)[:3, :3]


def rotation_angle_deg(rotation: np.ndarray) -> float:
    """The angle (degrees) of a (3, 3) rotation, e.g. how far ``level_view`` turns a camera."""
    cos = (float(np.trace(np.asarray(rotation, dtype=np.float64))) - 1.0) / 2.0
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def camera_rings(
    *,
    target: np.ndarray,
    heights: tuple[float, ...] = (0.25, 0.45, 0.65),
    per_ring: int = 12,
    radius: float = 0.40,
    azimuth_offset: float = 0.0,
) -> CameraRig:
    """Rings of cameras around the vertical axis through ``target``, all looking at it.

    target: (3,) world-frame point the cameras look at (the object's bounding-box centre).
    heights: camera heights above the table top (z = 0), metres; one ring per height.
    per_ring: cameras per ring, spaced 2π / per_ring apart in azimuth (12 → 30°).
    radius: horizontal distance from the vertical axis through ``target``, metres.
    azimuth_offset: azimuth of the first camera of every ring, radians (0 → along world +x).
    Cameras are ordered ring by ring (lowest first), then by azimuth.
    """
    if per_ring <= 0 or not heights:
        raise ValueError("camera_rings needs at least one ring with at least one camera")
    if radius <= 0:
        raise ValueError(f"camera ring radius must be positive, got {radius}")
    target = np.asarray(target, dtype=np.float64)
    extrinsics, positions, rings, hs = [], [], [], []
    for r, h in enumerate(heights):
        if h <= 0:
            raise ValueError(f"camera height must be above the table, got {h}")
        for j in range(per_ring):
            phi = azimuth_offset + 2.0 * math.pi * j / per_ring
            eye = np.array(
                [target[0] + radius * math.cos(phi), target[1] + radius * math.sin(phi), h]
            )
            extrinsics.append(look_at(eye=eye, target=target))
            positions.append(eye)
            rings.append(r)
            hs.append(h)
    return CameraRig(
        extrinsics=np.stack(extrinsics),
        positions=np.stack(positions),
        ring=np.asarray(rings),
        heights=np.asarray(hs, dtype=np.float64),
    )


def random_cameras(
    *,
    target: np.ndarray,
    rings: int,
    per_ring: int,
    distance_range: tuple[float, float],
    elevation_range_deg: tuple[float, float],
    rng: np.random.Generator,
) -> CameraRig:
    """``rings`` × ``per_ring`` cameras looking at ``target``, each at its own distance and
    elevation.

    target: (3,) world-frame point the cameras look at (its height above the table, z, adds to
    each camera's). distance_range: metres (lo, hi) from ``target``, drawn uniformly per camera.
    elevation_range_deg: degrees (lo, hi) above the horizontal through ``target``, drawn
    uniformly per camera, inside (0, 90). Within a ring the azimuths are 2π / per_ring apart
    from a random offset per ring, so every ring still goes all the way round. Ordered ring by
    ring, then by azimuth, like :func:`camera_rings`; ``ring`` numbers the groups (they share
    no height here).
    """
    lo, hi = (float(x) for x in distance_range)
    elo, ehi = (float(x) for x in elevation_range_deg)
    if rings <= 0 or per_ring <= 0:
        raise ValueError("random_cameras needs at least one ring with at least one camera")
    if not 0 < lo <= hi:
        raise ValueError(f"camera distance_range must satisfy 0 < lo <= hi, got {distance_range}")
    if not 0 < elo <= ehi < 90:
        raise ValueError(
            f"camera elevation_range_deg must satisfy 0 < lo <= hi < 90, got {elevation_range_deg}"
        )
    target = np.asarray(target, dtype=np.float64)
    n = rings * per_ring
    ring = np.repeat(np.arange(rings), per_ring)
    offsets = rng.uniform(0.0, 2.0 * math.pi, size=rings)
    phi = offsets[ring] + 2.0 * math.pi * np.tile(np.arange(per_ring), rings) / per_ring
    dist = rng.uniform(lo, hi, size=n)
    elev = np.deg2rad(rng.uniform(elo, ehi, size=n))
    horiz = dist * np.cos(elev)
    eyes = target + np.stack(
        [horiz * np.cos(phi), horiz * np.sin(phi), dist * np.sin(elev)], axis=1
    )
    return CameraRig(
        extrinsics=np.stack([look_at(eye=e, target=target) for e in eyes]),
        positions=eyes,
        ring=ring,
        heights=eyes[:, 2].copy(),
    )


def viewpoint(*, object_points: np.ndarray, table_plane: np.ndarray) -> tuple[float, float]:
    """Where the camera of one view stands: its distance (m) from the centroid of the observed
    object points and its elevation (degrees) above the table plane, seen from that centroid.

    object_points: (M, 3) camera frame (the camera at the origin), M ≥ 1. table_plane: (4,)
    n·x + d = 0 in the camera frame with n up (need not be unit). A camera below the table
    plane has a negative elevation.
    """
    pts = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0 or not np.isfinite(pts).all():
        raise ValueError("viewpoint needs at least one finite object point")
    normal = np.asarray(table_plane, dtype=np.float64)[:3]
    norm = float(np.linalg.norm(normal))
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"table_plane has no normal: {table_plane}")
    centre = pts.mean(axis=0)
    distance = float(np.linalg.norm(centre))
    if distance == 0.0:
        raise ValueError("the object points' centroid is at the camera")
    sine = float(np.dot(normal / norm, -centre) / distance)
    return distance, math.degrees(math.asin(min(1.0, max(-1.0, sine))))
