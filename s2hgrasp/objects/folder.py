"""Load a folder of user meshes as ``ObjectMesh`` objects (the alternative to the library).

Layout: ``ROOT/<category>/<name>.{obj,ply,stl,glb}``; files in deeper sub-folders belong to
their first-level folder's category. Files directly in ROOT get the category named after ROOT
itself (so pointing at ``.../mug/`` gives category "mug"). Other files (.mtl, textures) and
hidden entries are ignored. ``object_id = f"{category}/{file stem}"``.

Category ids: a category named like a library category gets that library id
(``CATEGORIES.index(name)``), so procedural and scanned mugs share a class; every other name
gets ``len(CATEGORIES) + rank`` in the sorted list of the folder's non-library names, so ids
never collide with library ids.

Each file goes through: read (a glb/gltf scene is flattened into one mesh with its node
transforms), scale to metres (``units``), a units sanity check (a bounding-box diagonal over
2 m read as metres is almost surely millimetres; under 5 mm read as mm/cm is almost surely
metres), repair (merge duplicate vertices, drop degenerate and duplicate faces, fill holes,
make winding consistent and normals outward), then a union through manifold3d of overlapping
closed parts (convex-decomposition style files) so inside tests see one solid. A file that
still is not a closed, consistently wound, positive-volume mesh is rejected with ``MeshError``
naming the file and the reason (or skipped with a warning when ``on_error="skip"``).
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh
from manifold3d import Manifold, Mesh64, OpType

from s2hgrasp.objects.library import CATEGORIES
from s2hgrasp.objects.mesh import MeshError, ObjectMesh

UNITS: tuple[str, ...] = ("m", "cm", "mm")
MESH_SUFFIXES: tuple[str, ...] = (".obj", ".ply", ".stl", ".glb")
_METRES_PER_UNIT = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_MAX_DIAGONAL = 2.0  # metres: nothing hand-graspable is larger
_MIN_DIAGONAL = 0.005  # metres: nothing hand-graspable is smaller


def _read(path: Path) -> trimesh.Trimesh:
    try:
        loaded = trimesh.load(str(path), process=False)
    except Exception as exc:  # trimesh raises many types for bad files
        reason = " ".join(str(exc).split())[:200]  # one line, whatever the parser said
        raise MeshError(f"{path}: cannot read mesh ({type(exc).__name__}: {reason})") from None
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh) and len(g.faces)]
        if not meshes:
            raise MeshError(f"{path}: the scene holds no triangle mesh")
        loaded = trimesh.util.concatenate(meshes)
    if not isinstance(loaded, trimesh.Trimesh):
        raise MeshError(f"{path}: not a triangle mesh (read as {type(loaded).__name__})")
    if len(loaded.faces) == 0 or len(loaded.vertices) < 4:
        raise MeshError(f"{path}: no triangles in the file")
    if not np.isfinite(loaded.vertices).all():
        raise MeshError(f"{path}: vertex coordinates are not finite")
    return loaded


def _check_units(path: Path, mesh: trimesh.Trimesh, units: str) -> None:
    diagonal = float(np.linalg.norm(mesh.extents))
    if units == "m" and diagonal > _MAX_DIAGONAL:
        raise MeshError(
            f"{path}: bounding-box diagonal {diagonal:.1f} m read with units='m'; "
            f"the file is almost certainly in millimetres (pass units='mm')"
        )
    if diagonal < _MIN_DIAGONAL:
        hint = " the file is probably in metres (pass units='m')" if units != "m" else ""
        raise MeshError(
            f"{path}: bounding-box diagonal {diagonal * 1000:.2f} mm with units={units!r} is "
            f"too small for a graspable object;{hint or ' check the units'}"
        )


def _open_edges(mesh: trimesh.Trimesh) -> int:
    return len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))


def _repair(path: Path, mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_normals(mesh, multibody=True)
    if not mesh.is_watertight:
        raise MeshError(
            f"{path}: not watertight after repair ({_open_edges(mesh)} open or non-manifold "
            f"edges; holes too large or complex to fill)"
        )
    if not mesh.is_winding_consistent:
        raise MeshError(f"{path}: face winding cannot be made consistent (non-orientable)")
    if mesh.body_count > 1 or mesh.volume <= 0:
        mesh = _union_bodies(path, mesh)
    if mesh.volume <= 0:
        raise MeshError(f"{path}: encloses no volume after repair")
    return mesh


def _union_bodies(path: Path, mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """Fuse closed parts (possibly overlapping) into one solid with manifold3d."""
    parts = []
    for body in mesh.split(only_watertight=False):
        if body.volume < 0:
            body.invert()
        solid = Manifold(
            Mesh64(
                vert_properties=np.ascontiguousarray(body.vertices, dtype=np.float64),
                tri_verts=np.ascontiguousarray(body.faces, dtype=np.uint64),
            )
        )
        if solid.is_empty():
            raise MeshError(f"{path}: a part is not a 2-manifold ({solid.status()})")
        parts.append(solid)
    fused = Manifold.batch_boolean(parts, OpType.Add)
    out = fused.to_mesh64()
    return trimesh.Trimesh(
        vertices=np.asarray(out.vert_properties, dtype=np.float64)[:, :3],
        faces=np.asarray(out.tri_verts, dtype=np.int64),
        process=False,
    )


def load_mesh_file(
    path: str | Path,
    *,
    category: str,
    category_id: int,
    units: str = "m",
    recenter: bool = True,
) -> ObjectMesh:
    """Read, scale, check and repair one mesh file; raises ``MeshError`` naming the file.

    units: the file's length unit ("m", "cm", "mm"). recenter: move the bounding-box centre to
    the origin (the object-frame convention); False keeps the file's own origin.
    """
    path = Path(path)
    if units not in UNITS:
        raise ValueError(f"bad units {units!r}: use one of {UNITS}")
    mesh = _read(path)
    mesh = trimesh.Trimesh(
        vertices=np.asarray(mesh.vertices, dtype=np.float64) * _METRES_PER_UNIT[units],
        faces=np.asarray(mesh.faces, dtype=np.int64),
        process=False,
    )
    _check_units(path, mesh, units)
    mesh = _repair(path, mesh)
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    if recenter:
        verts = verts - 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    return ObjectMesh(
        vertices=verts,
        faces=np.asarray(mesh.faces, dtype=np.int64),
        category=category,
        category_id=category_id,
        object_id=f"{category}/{path.stem}",
        source=str(path),
    )


def _mesh_files(root: Path) -> list[tuple[str, Path]]:
    """(category, file) for every mesh file under ``root``, sorted."""
    found = []
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if any(part.startswith(".") for part in rel.parts):
            continue
        if not path.is_file() or path.suffix.lower() not in MESH_SUFFIXES:
            continue
        category = rel.parts[0] if len(rel.parts) > 1 else root.name
        found.append((category, path))
    return sorted(found, key=lambda item: (item[0], str(item[1])))


def category_ids(names: list[str] | set[str]) -> dict[str, int]:
    """Library names keep their library id; others get len(CATEGORIES) + sorted rank."""
    others = sorted(n for n in set(names) if n not in CATEGORIES)
    ids = {n: CATEGORIES.index(n) for n in set(names) if n in CATEGORIES}
    ids.update({n: len(CATEGORIES) + i for i, n in enumerate(others)})
    return ids


def load_mesh_folder(
    path: str | Path,
    *,
    units: str = "m",
    recenter: bool = True,
    on_error: Literal["raise", "skip"] = "raise",
) -> list[ObjectMesh]:
    """Every mesh under ``path`` as an ``ObjectMesh`` (layout and rules: module docstring).

    units: length unit of the files ("m", "cm", "mm"). recenter: put each bounding-box centre
    at the origin. on_error: "raise" stops at the first bad file with its ``MeshError``;
    "skip" warns (``UserWarning`` with the same message) and goes on.
    Returns objects sorted by (category, file path).
    """
    root = Path(path).expanduser()
    if units not in UNITS:
        raise ValueError(f"bad units {units!r}: use one of {UNITS}")
    if on_error not in ("raise", "skip"):
        raise ValueError(f"bad on_error {on_error!r}: use 'raise' or 'skip'")
    if not root.is_dir():
        raise MeshError(f"{root}: not a folder")
    files = _mesh_files(root)
    if not files:
        raise MeshError(f"{root}: no mesh files ({', '.join(MESH_SUFFIXES)}) in the folder")
    ids = category_ids({category for category, _ in files})
    objects: list[ObjectMesh] = []
    seen: dict[str, Path] = {}
    for category, file in files:
        try:
            object_id = f"{category}/{file.stem}"
            if object_id in seen:
                raise MeshError(
                    f"{file}: object id {object_id!r} already used by {seen[object_id]}"
                )
            obj = load_mesh_file(
                file, category=category, category_id=ids[category], units=units, recenter=recenter
            )
        except MeshError as exc:
            if on_error == "raise":
                raise
            warnings.warn(f"skipping mesh: {exc}", UserWarning, stacklevel=2)
            continue
        seen[object_id] = file
        objects.append(obj)
    return objects
