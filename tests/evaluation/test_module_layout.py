"""The evaluation modules import each other in one direction only (scenes, records and paired
first, then report, then run and holding), and a record's CSV columns hold exactly the fields of
GraspMetrics."""

import ast
import dataclasses
from pathlib import Path

from s2hgrasp.evaluation.records import CSV_COLUMNS, GraspRecord, records_csv
from s2hgrasp.metrics import GraspMetrics

PACKAGE = Path(__file__).resolve().parents[2] / "s2hgrasp" / "evaluation"
# module -> the evaluation modules it may import (module level or inside a function).
ALLOWED = {
    "scenes": set(),
    "records": set(),
    "report": {"records"},
    "run": {"scenes", "records", "report"},
    "benchmark": set(),
    "denoiser": set(),
    "holding": {"report"},
    "paired": set(),
}


def _evaluation_imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            if node.module.startswith("s2hgrasp.evaluation."):
                found.add(node.module.rsplit(".", 1)[1])
            elif node.module == "s2hgrasp.evaluation":
                found |= {a.name for a in node.names}
        elif isinstance(node, ast.Import):
            found |= {
                a.name.rsplit(".", 1)[1] for a in node.names if a.name.startswith("s2hgrasp.eval")
            }
    return found


def test_no_import_cycle_between_the_evaluation_modules():
    modules = {p.stem for p in PACKAGE.glob("*.py")} - {"__init__"}
    assert modules == set(ALLOWED)  # a new module must say where it sits
    for name in modules:
        assert _evaluation_imports(PACKAGE / f"{name}.py") <= ALLOWED[name], name


def test_the_csv_holds_every_grasp_metric_once():
    names = [f.name for f in dataclasses.fields(GraspMetrics)]
    assert [c for c in CSV_COLUMNS if c in names] == names
    metrics = GraspMetrics(
        penetration_depth_cm=0.25,
        penetration_volume_cm3=1.5,
        intersection_volume_cm3=None,
        displacement_cm=2.0,
        contact=False,
        table_penetration_cm=0.0,
        fingers_in_contact=4,
    )
    record = GraspRecord(method="m", scene=0, grasp=0, object_id="o", category="c", pose_id=0,
                         view_id=0, sample_index=0, metrics=metrics, hand=[0.0] * 61)  # fmt: skip
    header, row = (line.split(",") for line in records_csv([record]).splitlines())
    cells = dict(zip(header, row, strict=True))
    assert [cells[n] for n in names] == ["0.25", "1.5", "", "2.0", "0", "0.0", "4"]
