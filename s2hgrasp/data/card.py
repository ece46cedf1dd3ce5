"""The dataset card: what a built S2HGD-style dataset holds and what was dropped, and why.

Written as ``card.json`` beside the data and printed as a summary at the end of a build. It is
computed from the unit files alone, so a sharded build and an unsharded one give the same card
(no timings in it; throughput is printed by the build script).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

from s2hgrasp.io import atomic_write_text

__all__ = ["DatasetCard", "card_from_units", "format_card", "load_card", "save_card"]


@dataclasses.dataclass
class DatasetCard:
    """Counts of a built dataset.

    objects_per_category: category -> objects in the object spec.
    scenes_total: objects × poses; scenes_kept: scenes with at least one sample.
    dropped_scenes: reason -> scenes ("no_valid_grasp", "missing_grasp_file", "no_visible_view").
    dropped_views: reason -> views dropped inside kept or view-less scenes.
    unsettled_poses: drops that hit the step limit before settle detection fired.
    grasps_total: grasps over all objects' files; touching_table_share: share of
    (grasp, pose) pairs rejected for touching the table.
    splits: split name -> {"train": samples, "test": samples, "test_objects": n}.
    """

    name: str
    objects: int
    categories: int
    objects_per_category: dict[str, int]
    objects_with_samples: int
    poses_per_object: int
    views_per_scene: int
    scenes_total: int
    scenes_kept: int
    samples: int
    points_per_sample: dict[str, int]
    full_points: int
    dropped_scenes: dict[str, int]
    dropped_views: dict[str, int]
    unsettled_poses: int
    grasps_total: int
    touching_table_share: float
    cameras: dict
    splits: dict[str, dict[str, int]]


def card_from_units(
    *, config, objects: Sequence, unit_metas: Sequence[dict], index: dict, splits: Sequence
) -> DatasetCard:
    """Summarize unit metadata (``read_unit_meta``) and the merged index into a card."""
    per_cat: dict[str, int] = {}
    for o in objects:
        per_cat[o.category] = per_cat.get(o.category, 0) + 1
    dropped_scenes: dict[str, int] = {}
    dropped_views: dict[str, int] = {}
    kept_scenes = 0
    with_samples = set()
    grasps_by_object: dict[int, int] = {}
    touching = pairs = unsettled = 0
    for m in unit_metas:
        unsettled += int(not m["settled"])
        for reason, count in m["dropped_views"].items():
            dropped_views[reason] = dropped_views.get(reason, 0) + count
        grasps_by_object[m["object_index"]] = m["n_grasps"]
        if m["status"] == "ok" or m["status"] == "no_valid_grasp":
            touching += m["n_touching_table"]
            pairs += m["n_grasps"]
        reason = m["status"]
        if reason == "ok":
            kept = m["views_total"] - sum(m["dropped_views"].values())
            if kept > 0:
                kept_scenes += 1
                with_samples.add(m["object_index"])
                continue
            reason = "no_visible_view"
        dropped_scenes[reason] = dropped_scenes.get(reason, 0) + 1
    cam = config.cameras
    intr = cam.intrinsics()
    return DatasetCard(
        name=config.name,
        objects=len(objects),
        categories=len(per_cat),
        objects_per_category=dict(sorted(per_cat.items())),
        objects_with_samples=len(with_samples),
        poses_per_object=config.settle.poses,
        views_per_scene=cam.views,
        scenes_total=len(unit_metas),
        scenes_kept=kept_scenes,
        samples=int(index["n_samples"]),
        points_per_sample={
            "object": config.cloud.object_points,
            "table": config.cloud.table_points,
        },
        full_points=config.cloud.full_points,
        dropped_scenes=dict(sorted(dropped_scenes.items())),
        dropped_views=dict(sorted(dropped_views.items())),
        unsettled_poses=unsettled,
        grasps_total=int(sum(grasps_by_object.values())),
        touching_table_share=touching / pairs if pairs else 0.0,
        cameras={
            "heights_m": list(cam.heights),
            "per_ring": cam.per_ring,
            "radius_m": cam.radius,
            "image": [cam.width, cam.height],
            "fx_px": round(intr.fx, 3),
            "hfov_deg": cam.hfov_deg,
            "depth_noise_std_m": cam.depth_noise_std,
            "distance_range_m": None if cam.distance_range is None else list(cam.distance_range),
            "elevation_range_deg": list(cam.elevation_range_deg),
        },
        splits={
            s.name: {
                "train": len(s.train),
                "test": len(s.test),
                "test_objects": len(s.test_objects),
            }
            for s in splits
        },
    )


def save_card(path: str | Path, card: DatasetCard) -> None:
    atomic_write_text(path, json.dumps(dataclasses.asdict(card), indent=1) + "\n")


def load_card(path: str | Path) -> DatasetCard:
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"dataset card {path} does not exist")
    return DatasetCard(**json.loads(path.read_text()))


def _camera_layout(cam: dict) -> str:
    """The card's camera line: the paper's rings, or the random cameras' ranges (cards written
    before random cameras have no ``distance_range_m``)."""
    rng = cam.get("distance_range_m")
    if rng is not None:
        elo, ehi = cam["elevation_range_deg"]
        return (
            f"{cam['per_ring']} per group at random distances {rng[0]:.2f}-{rng[1]:.2f} m and "
            f"elevations {elo:.0f}-{ehi:.0f} deg"
        )
    return (
        f"rings at {', '.join(f'{h:.2f}' for h in cam['heights_m'])} m, {cam['per_ring']} per "
        f"ring, radius {cam['radius_m']:.2f} m"
    )


def format_card(card: DatasetCard) -> str:
    """A printable summary of the card."""

    def counts(d: dict[str, int]) -> str:
        return ", ".join(f"{k} {v}" for k, v in d.items()) or "none"

    cam = card.cameras
    lines = [
        f"dataset {card.name}",
        f"  objects     {card.objects} in {card.categories} categories "
        f"({card.objects_with_samples} with samples)",
        f"  per category  {counts(card.objects_per_category)}",
        f"  scenes      {card.scenes_kept} kept of {card.scenes_total} "
        f"({card.poses_per_object} poses per object; {card.unsettled_poses} hit the step limit)",
        f"  views       {card.views_per_scene} per scene: {_camera_layout(cam)}, "
        f"{cam['image'][0]}x{cam['image'][1]} px, fx {cam['fx_px']:.1f} px",
        f"  samples     {card.samples} ({card.points_per_sample['object']} object + "
        f"{card.points_per_sample['table']} table points; {card.full_points} full-object points)",
        f"  grasps      {card.grasps_total} in the grasp files; "
        f"{100 * card.touching_table_share:.1f}% of (grasp, pose) pairs touch the table",
        f"  dropped scenes  {counts(card.dropped_scenes)}",
        f"  dropped views   {counts(card.dropped_views)}",
    ]
    for name, s in card.splits.items():
        lines.append(
            f"  split {name:<13} train {s['train']}, test {s['test']} "
            f"({s['test_objects']} test objects)"
        )
    return "\n".join(lines)
