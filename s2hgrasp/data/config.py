"""The dataset builder's configuration: every option of an S2HGD-style build and its default.

Defaults reproduce the paper's S2HGD recipe (§4 and §5.1): 10 resting poses per object from a
20 cm drop, 36 cameras in rings of 12 at 0.25 / 0.45 / 0.65 m, clouds of 1000 object + 1000
table points. YAML files in ``configs/data/`` hold only what differs; load them with
``s2hgrasp.config.load_config(BuildConfig, path, overrides)``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

from s2hgrasp.scenes.cameras import CameraIntrinsics
from s2hgrasp.scenes.settle import SettleSettings

__all__ = ["BuildConfig", "CameraConfig", "CloudConfig", "SettleConfig", "SplitConfig"]


@dataclasses.dataclass
class SettleConfig:
    """Drop-and-settle simulation (see ``s2hgrasp.scenes.settle``): how many drops per object,
    and the YAML-settable fields of :class:`SettleSettings`, whose defaults they take."""

    poses: int = 10  # resting poses per object, each from its own random drop
    drop_height: float = SettleSettings.drop_height
    max_steps: int = SettleSettings.max_steps
    rest_steps: int = SettleSettings.rest_steps
    linear_tol: float = SettleSettings.linear_tol
    angular_tol: float = SettleSettings.angular_tol
    lateral_friction: float = SettleSettings.lateral_friction

    def settings(self) -> SettleSettings:
        fields = {f.name for f in dataclasses.fields(SettleSettings)}
        mine = {k: v for k, v in dataclasses.asdict(self).items() if k in fields}
        return dataclasses.replace(SettleSettings(), **mine)


@dataclasses.dataclass
class CameraConfig:
    """Camera rings and the depth sensor (see ``s2hgrasp.scenes.cameras``)."""

    heights: tuple[float, ...] = (0.25, 0.45, 0.65)  # metres above the table top, one ring each
    per_ring: int = 12  # cameras per ring, evenly spaced in azimuth (12 → 30° apart)
    radius: float = 0.40  # horizontal distance from the object's vertical axis, metres
    width: int = 640
    height: int = 480
    hfov_deg: float = 60.0
    depth_noise_std: float = 0.0  # metres at 1 m depth, grows as z²; 0 = off, as in the paper
    # None: the paper's rings (heights, per_ring, radius). (lo, hi) metres: every camera of a
    # scene at its own seeded distance from the object's box centre in [lo, hi] and elevation in
    # elevation_range_deg (``s2hgrasp.scenes.cameras.random_cameras``), len(heights) × per_ring
    # cameras as before, so a model sees the cameras users hold, not three fixed rings.
    distance_range: tuple[float, float] | None = None
    elevation_range_deg: tuple[float, float] = (10.0, 75.0)

    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.from_fov(
            width=self.width, height=self.height, hfov_deg=self.hfov_deg
        )

    @property
    def views(self) -> int:
        return len(self.heights) * self.per_ring


@dataclasses.dataclass
class CloudConfig:
    """How a depth image becomes a sample's cloud.

    Rule for sparse views: a view with fewer than ``min_object_pixels`` object pixels (or fewer
    than ``min_table_pixels`` table pixels) is dropped and counted; a view with at least that
    many but fewer than ``object_points`` (``table_points``) pixels takes all of them and fills
    the rest by sampling those pixels again with replacement, so every cloud has exactly
    ``object_points + table_points`` points. Points are shuffled so order reveals no label.
    """

    object_points: int = 1000
    table_points: int = 1000
    full_points: int = 2048  # points on the complete object surface, the completion target
    min_object_pixels: int = 50
    min_table_pixels: int = 50


@dataclasses.dataclass
class SplitConfig:
    """View-S2HGD and Object-S2HGD test shares (see ``s2hgrasp.data.splits``)."""

    seed: int = 0
    view_test_fraction: float = 0.2  # share of each object's scenes (poses) held out
    object_test_fraction: float = 0.2  # share of each category's objects held out


@dataclasses.dataclass
class BuildConfig:
    """One dataset build.

    objects: an object spec for ``s2hgrasp.objects.iter_objects`` ("procedural:CATS:SEEDS" or
    a mesh folder). grasps: folder of per-object grasp files ``<object_id>.npz`` (object frame).
    hand: the hand model the grasps are expressed with ("open" or a MANO .pkl path).
    out: output folder. seed: base seed; every random draw derives from it and from the
    object's id, pose and view, never from the shard, so shards reproduce the unsharded build.
    """

    name: str = "s2hgd"
    objects: str = "procedural:all:0-4"
    grasps: str = "data/grasps/s2hgd"
    hand: str = "open"
    out: str = "data/built/s2hgd"
    seed: int = 0
    missing_grasps: Literal["error", "drop"] = "error"
    table_size: float = 1.2  # side of the square table top, metres
    table_clearance: float = 0.005  # a grasp with a hand vertex this close to the table touches it
    settle: SettleConfig = dataclasses.field(default_factory=SettleConfig)
    cameras: CameraConfig = dataclasses.field(default_factory=CameraConfig)
    cloud: CloudConfig = dataclasses.field(default_factory=CloudConfig)
    splits: SplitConfig = dataclasses.field(default_factory=SplitConfig)
    raycast_threads: int = 0  # 0 = all cores

    def validate(self) -> None:
        """Raise ValueError with one line on a value no build can use."""
        if self.settle.poses < 1:
            raise ValueError(f"settle.poses must be at least 1, got {self.settle.poses}")
        if self.cloud.object_points < 1 or self.cloud.table_points < 1:
            raise ValueError("cloud.object_points and cloud.table_points must be positive")
        if self.cloud.full_points < 1:
            raise ValueError("cloud.full_points must be positive")
        if self.cloud.min_object_pixels < 1 or self.cloud.min_table_pixels < 1:
            raise ValueError("cloud.min_object_pixels and cloud.min_table_pixels must be >= 1")
        for name in ("view_test_fraction", "object_test_fraction"):
            frac = getattr(self.splits, name)
            if not 0.0 <= frac < 1.0:
                raise ValueError(f"splits.{name} must lie in [0, 1), got {frac}")
        if self.table_size <= 0:
            raise ValueError(f"table_size must be positive, got {self.table_size}")
        self.cameras.intrinsics()
        cam = self.cameras
        if cam.distance_range is not None:
            lo, hi = cam.distance_range
            elo, ehi = cam.elevation_range_deg
            if not 0 < lo <= hi:
                raise ValueError(
                    f"cameras.distance_range must satisfy 0 < lo <= hi metres, got {[lo, hi]}"
                )
            if not 0 < elo <= ehi < 90:
                raise ValueError(
                    f"cameras.elevation_range_deg must satisfy 0 < lo <= hi < 90, got {[elo, ehi]}"
                )
