"""Evaluation outputs: the per-grasp CSV (``s2hgrasp.evaluation.records``), summary JSON, the
paper's Table 1 in Markdown, the per-category breakdown, the benchmark's target checks, and
renders of the best and worst cases.

Numbers follow the metric protocol of docs/design.md: penetration depth (cm) and GraspTTA
voxel penetration volume (cm³), simulation displacement mean and standard deviation (cm; the paper's
"Variance" row prints the standard deviation with a ±), contact ratio (%), and diversity
σ²_axis, σ²_angle printed ×10⁻² as in the paper; extras below the paper's rows: the exact
intersection volume of the two meshes and the table penetration. Means are over the grasps
that have the metric; diversity is over all grasps of a method (all scenes, all K).

Per-cloud diversity (``s2hgrasp.evaluation.run``: D grasps drawn per scene, 8 by default):
the means over clouds of the wrist spread (cm), the mean pairwise rotation angle (degrees),
σ²_axis / σ²_angle within the cloud (×10⁻²) and the number of distinct grasps (2 cm / 30°,
complete linkage), and the share of clouds with at least 3 distinct grasps. NaN ("–") when
the run drew fewer than 2 grasps per cloud. The GT column measures each scene's stored pool of
table-clear grasps (all of them; "grasps per cloud" is its mean size).

Table layout (the paper's Table 1): one row per metric, one column per method, "GT" first
when the scenes carry annotations.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from s2hgrasp.evaluation.records import (
    GT_METHOD,
    GraspRecord,
    badness,
    methods_in_order,
    sort_records,
    write_records_csv,
)
from s2hgrasp.io import atomic_write_text
from s2hgrasp.metrics import diversity, summarize
from s2hgrasp.metrics.diversity import MIN_DISTINCT
from s2hgrasp.metrics.perception import perception_outputs
from s2hgrasp.viz.render import (
    SKIN_RGBA,
    RenderMesh,
    RenderPoints,
    View,
    render_meshes,
    save_png,
)
from s2hgrasp.viz.tradeoff import plot_tradeoff

__all__ = [
    "MethodSummary",
    "ReportFiles",
    "TABLE_ROWS",
    "TargetCheck",
    "category_table_markdown",
    "check_targets",
    "correlation",
    "render_cases",
    "summarize_all",
    "summarize_by_category",
    "summarize_records",
    "table_markdown",
    "targets_markdown",
    "write_report",
]


def correlation(x: np.ndarray, y: np.ndarray) -> float:
    """Pearson correlation of two equal-length arrays; NaN when there are fewer than two values
    or either array is constant (the diagnosis scripts' per-hand and per-scene correlations)."""
    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(
            f"correlation needs two 1-D arrays of one length, got {x.shape}, {y.shape}"
        )
    if len(x) < 2 or x.std() == 0 or y.std() == 0:
        return float("nan")
    return float(np.corrcoef(x, y)[0, 1])


@dataclasses.dataclass
class MethodSummary:
    """Table numbers of one method (or one method on one category). NaN: not computed.

    diversity_*_var are the raw variances (the table prints them ×10⁻²). cloud_*: per-cloud
    diversity (module docstring) over ``num_clouds`` clouds of ``cloud_samples`` grasps each
    (0 / NaN: not measured): cloud_wrist_spread_cm, cloud_rotation_deg, cloud_axis_var /
    cloud_angle_var (raw), cloud_distinct (mean distinct grasps), cloud_distinct3_percent
    (clouds with ≥ 3 distinct grasps).
    """

    method: str
    num_grasps: int
    num_scenes: int
    penetration_depth_cm: float
    penetration_volume_cm3: float
    intersection_volume_cm3: float
    displacement_mean_cm: float
    displacement_std_cm: float
    contact_ratio_percent: float
    table_penetration_cm: float
    diversity_axis_var: float
    diversity_angle_var: float
    fingertips3_percent: float = math.nan
    table_clear_percent: float = math.nan
    seconds_per_grasp: float = math.nan
    num_clouds: int = 0
    cloud_samples: float = math.nan
    cloud_wrist_spread_cm: float = math.nan
    cloud_rotation_deg: float = math.nan
    cloud_axis_var: float = math.nan
    cloud_angle_var: float = math.nan
    cloud_distinct: float = math.nan
    cloud_distinct3_percent: float = math.nan


def _cloud_summary(records: Sequence[GraspRecord]) -> dict[str, Any]:
    """The cloud_* fields of :class:`MethodSummary`: means over the records that carry them
    (one per cloud)."""
    mine = [r for r in records if r.cloud_samples is not None and r.cloud_distinct is not None]
    if not mine:
        return {}

    def mean(name: str) -> float:
        return float(np.mean([float(getattr(r, name)) for r in mine]))

    distinct = np.asarray([r.cloud_distinct for r in mine])
    return {
        "num_clouds": len(mine),
        "cloud_samples": mean("cloud_samples"),
        "cloud_wrist_spread_cm": mean("cloud_wrist_spread_cm"),
        "cloud_rotation_deg": mean("cloud_rotation_deg"),
        "cloud_axis_var": mean("cloud_axis_var"),
        "cloud_angle_var": mean("cloud_angle_var"),
        "cloud_distinct": float(distinct.mean()),
        "cloud_distinct3_percent": 100.0 * float(np.mean(distinct >= MIN_DISTINCT)),
    }


def summarize_records(method: str, records: Sequence[GraspRecord]) -> MethodSummary:
    """The table numbers of ``records`` (all of one method)."""
    if not records:
        raise ValueError(f"no grasps to summarize for {method}")
    s = summarize([r.metrics for r in records])
    div = diversity(hand_pose=np.stack([r.hand_pose for r in records]))
    fingers = [f for r in records if (f := r.metrics.fingers_in_contact) is not None]
    table = [t for r in records if (t := r.metrics.table_penetration_cm) is not None]
    seconds = [r.sample_seconds for r in records if r.sample_seconds is not None]
    return MethodSummary(
        method=method,
        num_grasps=len(records),
        fingertips3_percent=100.0 * float(np.mean(np.asarray(fingers) >= 3))
        if fingers
        else math.nan,
        table_clear_percent=100.0 * float(np.mean(np.asarray(table) <= TABLE_CLEAR_CM))
        if table
        else math.nan,
        seconds_per_grasp=float(np.mean(seconds)) if seconds else math.nan,
        num_scenes=len({r.scene for r in records}),
        penetration_depth_cm=s["penetration_depth_cm_mean"],
        penetration_volume_cm3=s["penetration_volume_cm3_mean"],
        intersection_volume_cm3=s["intersection_volume_cm3_mean"],
        displacement_mean_cm=s["displacement_cm_mean"],
        displacement_std_cm=s["displacement_cm_std"],
        contact_ratio_percent=s["contact_ratio_percent"],
        table_penetration_cm=s["table_penetration_cm_mean"],
        diversity_axis_var=div.axis_var,
        diversity_angle_var=div.angle_var,
        **_cloud_summary(records),
    )


def summarize_all(records: Sequence[GraspRecord]) -> dict[str, MethodSummary]:
    """method -> summary, in table order."""
    return {
        m: summarize_records(m, [r for r in records if r.method == m])
        for m in methods_in_order(records)
    }


def summarize_by_category(records: Sequence[GraspRecord]) -> dict[str, dict[str, MethodSummary]]:
    """category -> method -> summary (categories sorted, methods in table order)."""
    out: dict[str, dict[str, MethodSummary]] = {}
    for cat in sorted({r.category for r in records}):
        mine = [r for r in records if r.category == cat]
        out[cat] = summarize_all(mine)
    return out


TABLE_CLEAR_CM = 0.5
"""A grasp is table-clear when no hand vertex lies more than 5 mm below the table plane."""

# (group, label, summary field, format, scale)
TABLE_ROWS: tuple[tuple[str, str, str, str, float], ...] = (
    ("Penetration", "Depth (cm) ↓", "penetration_depth_cm", "{:.2f}", 1.0),
    ("", "Volume (cm³) ↓", "penetration_volume_cm3", "{:.2f}", 1.0),
    ("Grasp displace", "Mean (cm) ↓", "displacement_mean_cm", "{:.2f}", 1.0),
    ("", "Variance (± std, cm) ↓", "displacement_std_cm", "±{:.2f}", 1.0),
    ("Contact", "Ratio (%) ↑", "contact_ratio_percent", "{:.2f}", 1.0),
    ("Diversity (σ²)", "Axis (10⁻²) ↑", "diversity_axis_var", "{:.2f}", 100.0),
    ("", "Angle (10⁻²) ↑", "diversity_angle_var", "{:.2f}", 100.0),
    ("Per-cloud diversity", "Grasps per cloud (GT: stored pool)", "cloud_samples", "{:.1f}", 1.0),
    ("", "Wrist spread (cm) ↑", "cloud_wrist_spread_cm", "{:.2f}", 1.0),
    ("", "Pairwise rotation (°) ↑", "cloud_rotation_deg", "{:.1f}", 1.0),
    ("", "In-cloud σ² axis (10⁻²) ↑", "cloud_axis_var", "{:.2f}", 100.0),
    ("", "In-cloud σ² angle (10⁻²) ↑", "cloud_angle_var", "{:.2f}", 100.0),
    ("", "Distinct grasps (2 cm / 30°) ↑", "cloud_distinct", "{:.2f}", 1.0),
    ("", "Clouds with ≥ 3 distinct (%) ↑", "cloud_distinct3_percent", "{:.1f}", 1.0),
    ("Extras", "Intersection volume (cm³) ↓", "intersection_volume_cm3", "{:.2f}", 1.0),
    ("", "Table penetration (cm) ↓", "table_penetration_cm", "{:.2f}", 1.0),
    ("", "Table-clear, ≤ 5 mm below (%) ↑", "table_clear_percent", "{:.1f}", 1.0),
    ("", "≥ 3 fingertips ≤ 5 mm (%) ↑", "fingertips3_percent", "{:.1f}", 1.0),
    ("", "Seconds per grasp", "seconds_per_grasp", "{:.3f}", 1.0),
    ("", "Grasps", "num_grasps", "{:d}", 1.0),
)


def _cell(value: float, fmt: str, scale: float) -> str:
    if isinstance(value, int) and fmt == "{:d}":
        return fmt.format(value)
    if value is None or not math.isfinite(float(value)):
        return "–"
    return fmt.format(float(value) * scale)


def table_markdown(summaries: dict[str, MethodSummary], *, title: str = "") -> str:
    """The paper's Table 1 layout: metric rows, one column per method (GT first)."""
    methods = list(summaries)
    lines = [f"### {title}", ""] if title else []
    lines.append("| | | " + " | ".join(methods) + " |")
    lines.append("|---|---|" + "---|" * len(methods))
    for group, label, key, fmt, scale in TABLE_ROWS:
        cells = [_cell(getattr(summaries[m], key), fmt, scale) for m in methods]
        lines.append(f"| {group} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


_CATEGORY_COLUMNS = (
    ("Depth (cm)", "penetration_depth_cm", "{:.2f}"),
    ("Volume (cm³)", "penetration_volume_cm3", "{:.2f}"),
    ("Displace (cm)", "displacement_mean_cm", "{:.2f}"),
    ("Contact (%)", "contact_ratio_percent", "{:.1f}"),
)


def category_table_markdown(by_category: dict[str, dict[str, MethodSummary]]) -> str:
    """Per-category breakdown: one table per metric, rows categories, columns methods."""
    seen = list(dict.fromkeys(m for per in by_category.values() for m in per))
    methods = sorted(seen, key=lambda m: (m != GT_METHOD, seen.index(m)))
    out = []
    for label, key, fmt in _CATEGORY_COLUMNS:
        out += [f"### {label}", "", "| category | grasps | " + " | ".join(methods) + " |"]
        out.append("|---|---|" + "---|" * len(methods))
        for cat, per in by_category.items():
            n = max(s.num_grasps for s in per.values())
            cells = [_cell(getattr(per[m], key), fmt, 1.0) if m in per else "–" for m in methods]
            out.append(f"| {cat or '?'} | {n} | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


# ---------------------------------------------------------------------------- files


@dataclasses.dataclass
class ReportFiles:
    """Paths written by :func:`write_report` (renders and plot may be empty / None)."""

    csv: Path
    summary_json: Path
    table_md: Path
    per_category_md: Path
    tradeoff_png: Path | None
    renders: list[Path]
    perception_md: Path | None = None


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_json_safe(v) for v in value]
    return value


def write_report(
    *,
    out_dir: str | Path,
    records: Sequence[GraspRecord],
    meta: dict[str, Any],
    title: str = "",
    scene_set: Any = None,
    hands: dict[str, Any] | None = None,
    renders: int = 3,
    plot: bool = True,
    roles: dict[str, str] | None = None,
    perception: Sequence[Any] = (),
) -> ReportFiles:
    """Write every evaluation output for ``records`` into ``out_dir``.

    meta: what was evaluated (stored in summary.json). scene_set / hands (method -> hand
    layer): needed for the best / worst renders (``renders`` of each per method; 0: none).
    roles: role -> column for the issue's target checks (``check_targets``), written to
    targets.md and summary.json; None: no checks. perception: per-scene
    ``s2hgrasp.metrics.perception.ScenePerception`` records (GSP / GCP), written to
    perception.md and summary.json["perception"]; empty: none.
    """
    out = Path(out_dir)
    records = sort_records(records)
    summaries = summarize_all(records)
    by_cat = summarize_by_category(records)
    csv_path = write_records_csv(out / "grasps.csv", records)
    table = table_markdown(summaries, title=title)
    table_path = out / "table.md"
    atomic_write_text(table_path, table)
    cat_path = out / "per_category.md"
    atomic_write_text(cat_path, category_table_markdown(by_cat))
    summary = {
        "meta": meta,
        "methods": {m: dataclasses.asdict(s) for m, s in summaries.items()},
        "per_category": {
            c: {m: dataclasses.asdict(s) for m, s in per.items()} for c, per in by_cat.items()
        },
    }
    if roles:
        checks = check_targets(summaries, roles)
        summary["targets"] = [dataclasses.asdict(c) for c in checks]
        atomic_write_text(out / "targets.md", targets_markdown(checks))
    perception_path = None
    if perception:
        block = perception_outputs(perception)
        summary["perception"] = block.summary
        perception_path = out / "perception.md"
        atomic_write_text(perception_path, block.markdown)
    json_path = out / "summary.json"
    atomic_write_text(json_path, json.dumps(_json_safe(summary), indent=2) + "\n")
    plot_path = None
    if plot:
        plot_path = plot_tradeoff(
            summaries=summaries, by_category=by_cat, path=out / "tradeoff.png"
        )
    render_paths: list[Path] = []
    if renders > 0 and scene_set is not None and hands:
        render_paths = render_cases(
            records=records,
            scene_set=scene_set,
            hands=hands,
            out_dir=out / "renders",
            count=renders,
        )
    return ReportFiles(
        csv=csv_path,
        summary_json=json_path,
        table_md=table_path,
        per_category_md=cat_path,
        tradeoff_png=plot_path,
        renders=render_paths,
        perception_md=perception_path,
    )


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def render_cases(
    *,
    records: Sequence[GraspRecord],
    scene_set: Any,
    hands: dict[str, Any],
    out_dir: str | Path,
    count: int = 3,
    size: int = 400,
) -> list[Path]:
    """PNG renders of each method's ``count`` best and worst grasps (ranking: ``badness``):
    the hand (skin), the object mesh placed in the scene (blue), the input cloud (object points
    red, table points grey), seen from the scene's camera."""
    out = Path(out_dir)
    paths: list[Path] = []
    direction = (0.25, -0.35, -1.0)  # camera frame: from the target back toward the sensor
    for method in methods_in_order(records):
        hand = hands.get(method)
        if hand is None:
            continue
        mine = sorted((r for r in records if r.method == method), key=badness)
        k = min(count, len(mine))
        cases = [("best", i + 1, r) for i, r in enumerate(mine[:k])]
        cases += [("worst", i + 1, r) for i, r in enumerate(reversed(mine[-k:]))]
        meshes = scene_set.meshes({r.object_id for _, _, r in cases})
        dtype = next((t.dtype for t in hand.buffers() if t.is_floating_point()), torch.float32)
        for kind, rank, r in cases:
            scene = scene_set.scene(r.scene)
            if scene is None:
                continue
            with torch.no_grad():
                hv = hand.forward_vector(torch.as_tensor(r.hand[None], dtype=dtype)).vertices
            obj = meshes[r.object_id]
            pose = scene.object_pose
            ov = np.asarray(obj.vertices) @ pose[:3, :3].T + pose[:3, 3]
            hv = hv[0].double().numpy()
            both = np.concatenate([hv, ov])
            lo, hi = both.min(axis=0), both.max(axis=0)
            centre, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
            near = np.linalg.norm(scene.points - centre, axis=1) < 2.0 * radius
            pts, lab = scene.points[near], scene.point_labels[near]
            view = View(
                direction=direction,
                up=(0.0, -1.0, 0.0),
                target=tuple(centre.tolist()),
                distance=1.25 * radius / math.sin(math.radians(15.0)),
            )
            image = render_meshes(
                meshes=[
                    RenderMesh(hv, hand.faces.cpu().numpy(), SKIN_RGBA),
                    RenderMesh(ov, np.asarray(obj.faces), (0.45, 0.6, 0.85, 0.6)),
                ],
                point_clouds=[
                    RenderPoints(pts[lab == 1], (0.85, 0.2, 0.2, 1.0), 0.002),
                    RenderPoints(pts[lab != 1], (0.55, 0.55, 0.55, 1.0), 0.002),
                ],
                view=view,
                width=size,
                height=size,
            )
            name = f"{_safe(method)}_{kind}_{rank}_scene{r.scene}_g{r.grasp}.png"
            paths.append(save_png(image=image, path=out / name))
    return paths


# ---------------------------------------------------------------------------- targets


@dataclasses.dataclass
class TargetCheck:
    """One benchmark target: the claim, the two numbers compared, and whether it holds."""

    claim: str
    value: float
    bound: float
    passed: bool


ROLES = ("ours", "gc", "no_gp", "pcn_gc", "pcn_dg")


def check_targets(summaries: dict[str, MethodSummary], roles: dict[str, str]) -> list[TargetCheck]:
    """The small benchmark's targets for the methods that are present.

    roles: role -> column name, roles from ``ROLES`` ("ours" is required): ours = S2HGrasp,
    gc = GraspCVAE, no_gp = DiffuGrasp without Global Perception, pcn_gc / pcn_dg = the
    two-stage pipelines. A check whose numbers are missing (NaN) fails.
    """
    unknown = sorted(set(roles) - set(ROLES))
    if unknown:
        raise ValueError(f"unknown roles {unknown}; use {', '.join(ROLES)}")
    for role, name in roles.items():
        if name not in summaries:
            raise ValueError(f"role {role}: no column named {name!r} ({', '.join(summaries)})")
    if "ours" not in roles:
        raise ValueError("the targets need the role 'ours'")
    ours = summaries[roles["ours"]]

    def check(claim: str, value: float, bound: float, less: bool) -> TargetCheck:
        ok = math.isfinite(value) and math.isfinite(bound)
        ok = ok and (value <= bound if less else value >= bound)
        return TargetCheck(claim=claim, value=value, bound=bound, passed=bool(ok))

    out = [check("contact ratio of ours ≥ 98 %", ours.contact_ratio_percent, 98.0, less=False)]
    if "gc" in roles:
        gc = summaries[roles["gc"]]
        out += [
            check(
                "penetration volume of ours ≤ 0.5 × GC's",
                ours.penetration_volume_cm3,
                0.5 * gc.penetration_volume_cm3,
                less=True,
            ),
            check(
                "displacement of ours ≤ 0.9 × GC's",
                ours.displacement_mean_cm,
                0.9 * gc.displacement_mean_cm,
                less=True,
            ),
            check(
                "diversity σ²_axis of ours ≥ 1.2 × GC's",
                ours.diversity_axis_var,
                1.2 * gc.diversity_axis_var,
                less=False,
            ),
            check(
                "diversity σ²_angle of ours ≥ 1.2 × GC's",
                ours.diversity_angle_var,
                1.2 * gc.diversity_angle_var,
                less=False,
            ),
        ]
    if "no_gp" in roles:
        out.append(
            check(
                "Global Perception lowers penetration volume ≥ 30 % (ours ≤ 0.7 × no-GP)",
                ours.penetration_volume_cm3,
                0.7 * summaries[roles["no_gp"]].penetration_volume_cm3,
                less=True,
            )
        )
    for role in ("pcn_gc", "pcn_dg"):
        if role in roles:
            other = summaries[roles[role]]
            label = roles[role]
            out += [
                check(
                    f"penetration volume of ours < {label}'s",
                    ours.penetration_volume_cm3,
                    other.penetration_volume_cm3,
                    less=True,
                ),
                check(
                    f"displacement of ours < {label}'s",
                    ours.displacement_mean_cm,
                    other.displacement_mean_cm,
                    less=True,
                ),
            ]
    return out


def targets_markdown(checks: Sequence[TargetCheck]) -> str:
    """A Markdown table of target checks (numbers in the table's units)."""
    lines = ["| target | ours | bound | holds |", "|---|---|---|---|"]
    for c in checks:
        lines.append(
            f"| {c.claim} | {_cell(c.value, '{:.3f}', 1.0)} | {_cell(c.bound, '{:.3f}', 1.0)} | "
            f"{'yes' if c.passed else 'NO'} |"
        )
    return "\n".join(lines) + "\n"
