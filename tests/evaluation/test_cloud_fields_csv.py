"""The per-cloud diversity fields of evaluation records survive the per-grasp CSV, and a CSV
written before those fields existed still reads (with the fields empty)."""

from __future__ import annotations

import numpy as np

from s2hgrasp.evaluation.records import CSV_COLUMNS, GraspRecord, read_records_csv, records_csv
from s2hgrasp.evaluation.report import summarize_records
from s2hgrasp.metrics import CloudDiversity, GraspMetrics


def _record(scene: int, grasp: int) -> GraspRecord:
    return GraspRecord(
        method="ours",
        scene=scene,
        grasp=grasp,
        object_id="box/b0",
        category="box",
        pose_id=0,
        view_id=1,
        sample_index=scene,
        metrics=GraspMetrics(
            penetration_depth_cm=0.5,
            penetration_volume_cm3=None,
            intersection_volume_cm3=None,
            displacement_cm=None,
            contact=True,
            table_penetration_cm=None,
            fingers_in_contact=None,
        ),
        hand=np.zeros(61, dtype=np.float32),
    )


def test_cloud_fields_round_trip_and_old_csv_reads(tmp_path):
    a, b, c = _record(0, 0), _record(0, 1), _record(1, 0)
    a.set_cloud(CloudDiversity(0.05, np.pi / 2, 0.01, 0.02, 4), samples=8)
    c.set_cloud(CloudDiversity(0.0, 0.0, 0.0, 0.0, 1), samples=8)
    path = tmp_path / "g.csv"
    path.write_text(records_csv([a, b, c]))
    got = read_records_csv(path)
    assert got[0].cloud_wrist_spread_cm == 5.0 and got[0].cloud_rotation_deg == 90.0
    assert got[0].cloud_distinct == 4 and got[0].cloud_samples == 8
    assert got[1].cloud_samples is None and got[1].cloud_distinct is None
    s = summarize_records("ours", got)
    assert s.num_clouds == 2 and s.cloud_distinct == 2.5 and s.cloud_distinct3_percent == 50.0
    assert s.cloud_wrist_spread_cm == 2.5 and s.cloud_rotation_deg == 45.0

    # The same CSV without the cloud_* columns (the format before them).
    keep = [i for i, name in enumerate(CSV_COLUMNS) if not name.startswith("cloud_")]
    lines = [",".join(np.array(line.split(","))[keep]) for line in path.read_text().splitlines()]
    old = tmp_path / "old.csv"
    old.write_text("\n".join(lines) + "\n")
    back = read_records_csv(old)
    assert [r.cloud_samples for r in back] == [None] * 3
    assert [r.metrics.penetration_depth_cm for r in back] == [0.5] * 3
    assert summarize_records("ours", back).num_clouds == 0
