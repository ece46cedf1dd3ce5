"""Per-grasp records of an evaluation and their CSV: one row per scored grasp, the shard files
of a sharded run (``--shard K/N``) and their merge.

A :class:`GraspRecord` holds the grasp's keys (method, scene, object, pose, view), its scores as
one ``s2hgrasp.metrics.GraspMetrics``, its 61 hand parameters (so the per-shard CSVs are all the
merge step needs), its sampling time and the per-cloud diversity of its scene (on grasp 0; see
``s2hgrasp.evaluation.run``). The CSV has one column per field, the metrics flattened.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from s2hgrasp.hand.params import HAND_DIM, HAND_POSE
from s2hgrasp.io import atomic_write_text
from s2hgrasp.metrics import GraspMetrics

__all__ = [
    "CSV_COLUMNS",
    "GT_METHOD",
    "GraspRecord",
    "badness",
    "chosen_methods",
    "merge_shards",
    "methods_in_order",
    "read_records_csv",
    "records_csv",
    "shard_csv_path",
    "shard_meta_path",
    "sort_records",
    "write_records_csv",
]

GT_METHOD = "GT"


@dataclasses.dataclass
class GraspRecord:
    """One scored grasp: one row of the per-grasp CSV.

    method: column name ("GT" for the annotations); scene / grasp: scene position and index of
    the grasp among the scene's K; metrics: its scores (a field None: not computed; its
    fingers_in_contact counts the fingertips, distal phalanx zones, within 5 mm of the object);
    hand: (61,) float the grasp, camera frame. sample_seconds: wall time of sampling its batch
    divided by the batch's drawn grasps (None for annotations). cloud_*: the per-cloud
    diversity of its scene's D drawn grasps (``s2hgrasp.evaluation.run``), on the record of
    grasp 0 only (None elsewhere and when D < 2): cloud_samples D, cloud_wrist_spread_cm,
    cloud_rotation_deg (mean pairwise angle), cloud_axis_var / cloud_angle_var (σ² within the
    cloud, raw), cloud_distinct (distinct grasps).
    """

    method: str
    scene: int
    grasp: int
    object_id: str
    category: str
    pose_id: int
    view_id: int
    sample_index: int
    metrics: GraspMetrics
    hand: np.ndarray
    sample_seconds: float | None = None
    cloud_samples: int | None = None
    cloud_wrist_spread_cm: float | None = None
    cloud_rotation_deg: float | None = None
    cloud_axis_var: float | None = None
    cloud_angle_var: float | None = None
    cloud_distinct: int | None = None

    def set_cloud(self, d: Any, *, samples: int) -> None:
        """Store ``d`` (a ``CloudDiversity`` of ``samples`` grasps) in the cloud_* fields."""
        self.cloud_samples = int(samples)
        self.cloud_wrist_spread_cm = 100.0 * float(d.wrist_spread)
        self.cloud_rotation_deg = math.degrees(float(d.rotation_spread))
        self.cloud_axis_var = float(d.axis_var)
        self.cloud_angle_var = float(d.angle_var)
        self.cloud_distinct = int(d.distinct)

    @property
    def hand_pose(self) -> np.ndarray:
        return np.asarray(self.hand)[HAND_POSE]


def badness(record: GraspRecord) -> float:
    """Ranking of best / worst cases: penetration volume (cm³) + displacement (cm), plus 10
    for a grasp that does not touch the object (missing metrics count as 0)."""
    m = record.metrics
    vol = m.penetration_volume_cm3 or 0.0
    disp = m.displacement_cm or 0.0
    miss = 10.0 if m.contact is False else 0.0
    value = vol + disp + miss
    return value if math.isfinite(value) else math.inf


# The CSV's columns: the keys, the metrics (GraspMetrics' fields) and the sampling time, the
# per-cloud diversity, the 61 hand parameters.
_METRIC_FIELDS = (
    "penetration_depth_cm",
    "penetration_volume_cm3",
    "intersection_volume_cm3",
    "displacement_cm",
    "contact",
    "table_penetration_cm",
    "fingers_in_contact",
)  # GraspMetrics' fields, in its order
# Per-cloud diversity, on the record of each scene's grasp 0 (GraspRecord.cloud_*).
_CLOUD_FIELDS = (
    "cloud_samples",
    "cloud_wrist_spread_cm",
    "cloud_rotation_deg",
    "cloud_axis_var",
    "cloud_angle_var",
    "cloud_distinct",
)
_KEY_FIELDS = ("method", "scene", "grasp", "object_id", "category", "pose_id", "view_id",
               "sample_index")  # fmt: skip
HAND_COLUMNS = tuple(f"hand_{i:02d}" for i in range(HAND_DIM))
CSV_COLUMNS = (*_KEY_FIELDS, *_METRIC_FIELDS, "sample_seconds", *_CLOUD_FIELDS, *HAND_COLUMNS)
# Before per-cloud diversity; still read (the cloud_* fields stay empty).
_CSV_COLUMNS_NO_CLOUD = (*_KEY_FIELDS, *_METRIC_FIELDS, "sample_seconds", *HAND_COLUMNS)


def methods_in_order(records: Sequence[GraspRecord]) -> list[str]:
    """Methods in first-seen order, "GT" first."""
    seen = list(dict.fromkeys(r.method for r in records))
    return sorted(seen, key=lambda m: (m != GT_METHOD, seen.index(m)))


def chosen_methods(available: Sequence[str], wanted: Sequence[str] | None) -> list[str]:
    """The methods a script reports: ``wanted`` (a ``--method`` list, duplicates dropped, in its
    order) or, when it is empty or None, every one of ``available`` in its order. A one-line
    ValueError names the wanted methods that are not available."""
    if not wanted:
        return list(dict.fromkeys(available))
    missing = [m for m in dict.fromkeys(wanted) if m not in set(available)]
    if missing:
        known = "; ".join(dict.fromkeys(available))
        raise ValueError(f"--method: {'; '.join(missing)}: not among the methods ({known})")
    return list(dict.fromkeys(wanted))


def sort_records(records: Sequence[GraspRecord]) -> list[GraspRecord]:
    """Table order of methods, then scene, then grasp (the unsharded order)."""
    order = {m: i for i, m in enumerate(methods_in_order(records))}
    return sorted(records, key=lambda r: (order[r.method], r.scene, r.grasp))


# ---------------------------------------------------------------------------- CSV


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def records_csv(records: Sequence[GraspRecord]) -> str:
    """The per-grasp CSV text (header ``CSV_COLUMNS``; empty cells: not computed)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for r in records:
        row = [_fmt(getattr(r, k)) for k in _KEY_FIELDS]
        row += [_fmt(getattr(r.metrics, k)) for k in _METRIC_FIELDS]
        row += [_fmt(r.sample_seconds)] + [_fmt(getattr(r, k)) for k in _CLOUD_FIELDS]
        row += [repr(float(x)) for x in np.asarray(r.hand, dtype=np.float32)]
        writer.writerow(row)
    return buf.getvalue()


def write_records_csv(path: str | Path, records: Sequence[GraspRecord]) -> Path:
    """Write the per-grasp CSV atomically."""
    atomic_write_text(path, records_csv(records))
    return Path(path)


def _opt_float(text: str) -> float | None:
    return None if text == "" else float(text)


def _opt_int(text: str | None) -> int | None:
    return None if text is None or text == "" else int(text)


def _cloud_fields(row: dict[str, str]) -> dict[str, Any]:
    """The cloud_* fields of a CSV row (None when empty or when the CSV predates them)."""
    ints = ("cloud_samples", "cloud_distinct")
    return {k: (_opt_int if k in ints else _opt_float)(row.get(k) or "") for k in _CLOUD_FIELDS}


def read_records_csv(path: str | Path) -> list[GraspRecord]:
    """Read a per-grasp CSV written by :func:`write_records_csv` (one-line ValueError if not)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"grasp CSV {path} does not exist")
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = tuple(reader.fieldnames or ())
        if header not in (CSV_COLUMNS, _CSV_COLUMNS_NO_CLOUD):
            raise ValueError(f"{path} is not an s2hgrasp evaluation CSV (unexpected header)")
        out = []
        try:
            for row in reader:
                out.append(
                    GraspRecord(
                        method=row["method"],
                        scene=int(row["scene"]),
                        grasp=int(row["grasp"]),
                        object_id=row["object_id"],
                        category=row["category"],
                        pose_id=int(row["pose_id"]),
                        view_id=int(row["view_id"]),
                        sample_index=int(row["sample_index"]),
                        metrics=GraspMetrics(
                            penetration_depth_cm=_opt_float(row["penetration_depth_cm"]),
                            penetration_volume_cm3=_opt_float(row["penetration_volume_cm3"]),
                            intersection_volume_cm3=_opt_float(row["intersection_volume_cm3"]),
                            displacement_cm=_opt_float(row["displacement_cm"]),
                            contact=None if row["contact"] == "" else row["contact"] == "1",
                            table_penetration_cm=_opt_float(row["table_penetration_cm"]),
                            fingers_in_contact=_opt_int(row["fingers_in_contact"]),
                        ),
                        sample_seconds=_opt_float(row["sample_seconds"]),
                        **_cloud_fields(row),
                        hand=np.array([float(row[c]) for c in HAND_COLUMNS], dtype=np.float32),
                    )
                )
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{path}: bad row {reader.line_num}: {exc}") from None
    return out


# ---------------------------------------------------------------------------- shards


def shard_csv_path(out_dir: str | Path, shard: tuple[int, int]) -> Path:
    k, n = shard
    return Path(out_dir) / "shards" / f"shard_{k:03d}_of_{n:03d}.csv"


def shard_meta_path(out_dir: str | Path) -> Path:
    return Path(out_dir) / "shards" / "meta.json"


def merge_shards(out_dir: str | Path) -> tuple[list[GraspRecord], dict[str, Any]]:
    """All shards' records (in the unsharded order) and the run's meta; a one-line ValueError
    naming the missing shards when some have not finished."""
    meta_path = shard_meta_path(out_dir)
    if not meta_path.is_file():
        raise ValueError(f"{out_dir}: no shards/meta.json (run the shards first)")
    meta = json.loads(meta_path.read_text())
    n = int(meta["num_shards"])
    missing = [k for k in range(n) if not shard_csv_path(out_dir, (k, n)).is_file()]
    if missing:
        raise ValueError(f"{out_dir}: shards {missing[:8]} of {n} have not finished")
    records: list[GraspRecord] = []
    for k in range(n):
        records += read_records_csv(shard_csv_path(out_dir, (k, n)))
    if not records:
        raise ValueError(f"{out_dir}: the shards hold no grasps")
    return sort_records(records), meta
