"""Per-category and overall tables of the grasp-synthesis targets.

Reads a folder of grasp files and reports, of the kept grasps: mean displacement (cm), mean
penetration depth (cm), mean GraspTTA penetration volume (cm³), contact ratio, the share with
at least 3 fingers touching (≤ 5 mm), the diversity σ²_angle / σ²_axis (docs/design.md
metric 5, ×10⁻² in the table), and the yield: the share of objects with at least
``min_kept`` grasps.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s2hgrasp.grasps.io import GraspSet, iter_grasp_files, load_grasps
from s2hgrasp.metrics import diversity


@dataclass
class TargetRow:
    """One row of the target table (a category, or "all")."""

    name: str
    objects: int
    grasps: int
    attempted: int
    displacement_cm: float
    penetration_depth_cm: float
    penetration_volume_cm3: float
    contact_percent: float
    three_fingers_percent: float
    angle_var: float
    axis_var: float
    yield_percent: float  # objects with ≥ min_kept grasps


def _row(name: str, sets: list[GraspSet], *, min_kept: int) -> TargetRow:
    n = sum(len(s) for s in sets)
    cat = {
        f: np.concatenate([getattr(s, f) for s in sets]) if sets else np.zeros(0)
        for f in (
            "displacement_cm",
            "penetration_depth_cm",
            "penetration_volume_cm3",
            "contact",
            "fingers_in_contact",
        )
    }
    poses = np.concatenate([s.hand[:, 10:55] for s in sets]) if n else np.zeros((0, 45))
    div = diversity(hand_pose=poses) if n > 1 else None

    def mean(x: np.ndarray) -> float:
        return float(np.mean(x)) if len(x) else float("nan")

    return TargetRow(
        name=name,
        objects=len(sets),
        grasps=n,
        attempted=sum(s.attempted for s in sets),
        displacement_cm=mean(cat["displacement_cm"]),
        penetration_depth_cm=mean(cat["penetration_depth_cm"]),
        penetration_volume_cm3=mean(cat["penetration_volume_cm3"]),
        contact_percent=100 * mean(cat["contact"].astype(float)),
        three_fingers_percent=100 * mean((cat["fingers_in_contact"] >= 3).astype(float)),
        angle_var=div.angle_var if div else float("nan"),
        axis_var=div.axis_var if div else float("nan"),
        yield_percent=100 * mean(np.array([len(s) >= min_kept for s in sets], dtype=float)),
    )


def target_table(*, grasp_dir: str | Path, min_kept: int = 8) -> list[TargetRow]:
    """Rows per category (sorted) and a last row "all" over every grasp file in the folder."""
    files = iter_grasp_files(grasp_dir)
    if not files:
        raise ValueError(f"no grasp files in {grasp_dir}")
    sets = [load_grasps(p) for p in files]
    by_cat: dict[str, list[GraspSet]] = {}
    for s in sets:
        by_cat.setdefault(s.category, []).append(s)
    rows = [_row(c, by_cat[c], min_kept=min_kept) for c in sorted(by_cat)]
    rows.append(_row("all", sets, min_kept=min_kept))
    return rows


def format_table(rows: list[TargetRow], *, min_kept: int = 8) -> str:
    """A fixed-width text table; targets in the header line."""
    head = (
        f"{'category':<12} {'obj':>4} {'kept':>5} {'tried':>6} {'disp cm':>8} {'depth cm':>8} "
        f"{'vol cm3':>8} {'contact%':>8} {'>=3f %':>7} {'ang e-2':>8} {'axis e-2':>8} "
        f"{f'>={min_kept} %':>7}"
    )
    target = (
        f"{'target':<12} {'':>4} {'':>5} {'':>6} {'<=1.5':>8} {'<=0.3':>8} {'<=3':>8} "
        f"{'100':>8} {'>=80':>7} {'>=5':>8} {'':>8} {'>=90':>7}"
    )
    lines = [head, target, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r.name:<12} {r.objects:>4} {r.grasps:>5} {r.attempted:>6} {r.displacement_cm:>8.2f} "
            f"{r.penetration_depth_cm:>8.3f} {r.penetration_volume_cm3:>8.2f} "
            f"{r.contact_percent:>8.1f} {r.three_fingers_percent:>7.1f} {100 * r.angle_var:>8.2f} "
            f"{100 * r.axis_var:>8.2f} {r.yield_percent:>7.1f}"
        )
    return "\n".join(lines)
