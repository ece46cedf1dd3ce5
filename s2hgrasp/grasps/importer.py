"""Import of real grasp annotations given as MANO parameters per object (OakInk-style).

Accepted layout. A source is one of

- a JSON file ``{object_id: [grasp, ...], ...}``;
- a pickle file with the same dict (read with a restricted unpickler: only builtin
  containers and numpy arrays, nothing that can run code);
- a folder of per-object files ``<object_id>.json`` or ``<object_id>.pkl``, each holding a
  list of grasps or ``{"grasps": [...], "units": "mm"}``.

One grasp is a mapping with (aliases in brackets)

- ``pose`` [``mano_pose``] (48,): global orientation (3) then the 15 finger joints (45),
  axis-angle in MANO joint order — or ``global_orient`` (3) and ``hand_pose`` (45) apart;
- ``shape`` [``betas``] (10,), optional (zeros);
- ``trans`` [``transl``] (3,): smplx translation, in the file's units.

Units: ``units`` is "m" (default) or "mm", per file or per call; only the translation is
scaled. Pose convention: flat-hand mean (θ = 0 is the flat hand, as docs/design.md). Files made with
``flat_hand_mean=False`` (the MANO default: θ relative to the mean pose) need
``flat_hand_mean=False`` here; the hand model's ``hands_mean`` is then added.
Frame: the grasps must be in the frame of our object (docs/interfaces.md: bounding-box
centre at the origin, metres) or, with ``frame="mesh_file"``, in the frame of the mesh file
the object was loaded from; the importer then shifts them by the same translation the loader
applied (a pure translation; a loader that also rotated or scaled unevenly is refused).

Every grasp goes through the same metric filter and file format as synthesized ones.
"""

from __future__ import annotations

import io
import json
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
import trimesh

from s2hgrasp.grasps.filter import FilterConfig, rejection_reason
from s2hgrasp.grasps.io import GraspSet

UNIT_SCALE = {"m": 1.0, "mm": 1e-3}


class AnnotationError(ValueError):
    """An annotation file that does not follow the accepted layout."""


class _SafeUnpickler(pickle.Unpickler):
    _ALLOWED = {
        ("numpy", "ndarray"),
        ("numpy", "dtype"),
        ("numpy.core.multiarray", "_reconstruct"),
        ("numpy._core.multiarray", "_reconstruct"),
        ("numpy.core.multiarray", "scalar"),
        ("numpy._core.multiarray", "scalar"),
        ("builtins", "dict"),
        ("builtins", "list"),
        ("collections", "OrderedDict"),
    }

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) in self._ALLOWED:
            return super().find_class(module, name)
        raise AnnotationError(f"pickle refers to {module}.{name}, which is not allowed")


def _read(path: Path) -> Any:
    try:
        if path.suffix == ".json":
            return json.loads(path.read_text())
        if path.suffix in (".pkl", ".pickle"):
            return _SafeUnpickler(io.BytesIO(path.read_bytes())).load()
    except (OSError, json.JSONDecodeError, pickle.UnpicklingError, EOFError) as exc:
        raise AnnotationError(f"{path}: cannot read: {exc}") from None
    raise AnnotationError(f"{path}: expected a .json or .pkl file")


def _vector(
    g: dict[str, Any], names: tuple[str, ...], size: int, *, where: str
) -> np.ndarray | None:
    for name in names:
        if name in g:
            v = np.asarray(g[name], dtype=np.float64).reshape(-1)
            if v.shape != (size,) or not np.all(np.isfinite(v)):
                raise AnnotationError(f"{where}: {name} must be {size} finite numbers")
            return v
    return None


def mano_to_vector(*, grasp: dict[str, Any], unit_scale: float, where: str) -> np.ndarray:
    """One annotation mapping -> (61,) [β | θ | R | T] (θ as given, T in metres)."""
    if not isinstance(grasp, dict):
        raise AnnotationError(f"{where}: a grasp must be a mapping, got {type(grasp).__name__}")
    pose = _vector(grasp, ("pose", "mano_pose"), 48, where=where)
    if pose is None:
        orient = _vector(grasp, ("global_orient",), 3, where=where)
        hand_pose = _vector(grasp, ("hand_pose",), 45, where=where)
        if orient is None or hand_pose is None:
            raise AnnotationError(f"{where}: needs pose (48) or global_orient (3) + hand_pose (45)")
        pose = np.concatenate([orient, hand_pose])
    betas = _vector(grasp, ("shape", "betas"), 10, where=where)
    trans = _vector(grasp, ("trans", "transl"), 3, where=where)
    if trans is None:
        raise AnnotationError(f"{where}: needs trans (3)")
    betas = np.zeros(10) if betas is None else betas
    return np.concatenate([betas, pose[3:], pose[:3], trans * unit_scale])


@dataclass
class Annotations:
    """Parsed annotations: object id -> (K, 61) float64 (translation in metres)."""

    hands: dict[str, np.ndarray]
    source: str


def read_annotations(*, path: str | Path, units: Literal["m", "mm"] | None = None) -> Annotations:
    """Read a JSON / pickle file or a folder of per-object files (module docstring)."""
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix in (".json", ".pkl", ".pickle"))
        if not files:
            raise AnnotationError(f"{path}: no .json or .pkl annotation files")
        entries = {p.stem: (_read(p), p) for p in files}
    elif path.is_file():
        data = _read(path)
        if not isinstance(data, dict):
            raise AnnotationError(f"{path}: expected a mapping object_id -> grasps")
        entries = {str(k): (v, path) for k, v in data.items()}
    else:
        raise AnnotationError(f"annotation path {path} does not exist")
    hands: dict[str, np.ndarray] = {}
    for object_id, (entry, file) in entries.items():
        file_units = units
        grasps = entry
        if isinstance(entry, dict):
            if "grasps" not in entry:
                raise AnnotationError(f"{file}: {object_id}: a mapping needs a 'grasps' list")
            grasps = entry["grasps"]
            file_units = units or entry.get("units")
        file_units = file_units or "m"
        if file_units not in UNIT_SCALE:
            raise AnnotationError(f"{file}: units must be 'm' or 'mm', got {file_units!r}")
        if not isinstance(grasps, list):
            raise AnnotationError(f"{file}: {object_id}: grasps must be a list")
        hands[object_id] = np.array(
            [
                mano_to_vector(
                    grasp=g, unit_scale=UNIT_SCALE[file_units], where=f"{file}: {object_id}[{i}]"
                )
                for i, g in enumerate(grasps)
            ]
        ).reshape(-1, 61)
    return Annotations(hands=hands, source=str(path))


def mesh_file_offset(*, obj: Any) -> np.ndarray:
    """(3,) translation from the mesh file's frame to the object frame (metres).

    The loader may re-centre and rescale uniformly (units); a rotation or uneven scale is
    refused, because then the annotation frame cannot be recovered.
    """
    source = Path(str(obj.source))
    if not source.is_file():
        raise AnnotationError(f"{obj.object_id}: frame=mesh_file needs the mesh file, got {source}")
    raw = trimesh.load(source, force="mesh", process=False)
    raw_lo, raw_hi = raw.vertices.min(axis=0), raw.vertices.max(axis=0)
    ours = np.asarray(obj.vertices)
    lo, hi = ours.min(axis=0), ours.max(axis=0)
    scale = (hi - lo) / np.maximum(raw_hi - raw_lo, 1e-12)
    if not np.allclose(scale, scale.mean(), rtol=1e-3):
        raise AnnotationError(
            f"{obj.object_id}: the loader changed the mesh beyond a shift and uniform scale"
        )
    return (lo + hi) / 2 - (raw_lo + raw_hi) / 2 * scale.mean()


@dataclass
class ImportResult:
    """Kept grasps of one object and why the others were dropped."""

    grasps: GraspSet
    rejected: dict[str, int]


def import_object_grasps(
    *,
    hands: np.ndarray,
    obj: Any,
    hand: torch.nn.Module,
    hand_model: str,
    scorer: Any,
    filter_cfg: FilterConfig,
    source: str,
    plane: np.ndarray | None = None,
    flat_hand_mean: bool = True,
    frame: Literal["object", "mesh_file"] = "object",
) -> ImportResult:
    """Score the annotated ``hands`` (K, 61) of ``obj`` and keep those that pass the filter.

    scorer: a :class:`~s2hgrasp.grasps.synthesize.GraspScorer` for this hand.
    """
    from s2hgrasp.grasps.synthesize import CHEAP_METRICS, grasp_set_from_metrics

    H = torch.as_tensor(np.asarray(hands, dtype=np.float64).reshape(-1, 61), dtype=torch.float32)
    if not flat_hand_mean:
        mean = getattr(hand, "hands_mean", None)
        if mean is None:
            raise AnnotationError(f"hand model {hand_model} has no hands_mean to add")
        H[:, 10:55] += torch.as_tensor(np.asarray(mean, dtype=np.float32).reshape(45))
    if frame == "mesh_file":
        H[:, 58:61] += torch.as_tensor(mesh_file_offset(obj=obj), dtype=torch.float32)
    kept_h, kept_m, rejected = [], [], {}
    if len(H):
        with torch.no_grad():
            verts = hand.forward_vector(H.to(hand.device)).vertices.double().cpu().numpy()
        metrics = scorer.score(
            hand_vertices=verts, obj=obj, plane=plane, metrics=(*CHEAP_METRICS, "displacement")
        )
        for h, m in zip(H.numpy(), metrics, strict=True):
            reason = rejection_reason(metrics=m, cfg=filter_cfg, has_table=plane is not None)
            if reason is None:
                kept_h.append(h)
                kept_m.append(m)
            else:
                rejected[reason] = rejected.get(reason, 0) + 1
    grasps = grasp_set_from_metrics(
        hand=np.array(kept_h, dtype=np.float32).reshape(-1, 61),
        metrics=kept_m,
        hand_model=hand_model,
        object_id=obj.object_id,
        category=obj.category,
        seed=0,
        source=f"imported:{source}",
        attempted=len(H),
    )
    return ImportResult(grasps=grasps, rejected=rejected)
