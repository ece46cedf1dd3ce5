"""Reading MANO-format hand files: the official ``MANO_RIGHT.pkl`` and ``.npz`` with the same keys.

The MANO release (Romero et al., 2017) is a Python-2 pickle whose arrays are chumpy ``Ch``
objects and whose ``J_regressor`` is a ``scipy.sparse`` matrix. We read it WITHOUT the chumpy
package: a restricted unpickler maps every ``chumpy.*`` class to a stand-in that records the
pickled state (a ``Ch`` pickles its ``__dict__``, whose ``x`` is the array) and any other
class outside numpy / scipy.sparse / a few builtins is refused, so a hand file cannot run code.

Keys used: ``v_template (V, 3)``, ``shapedirs (V, 3, >=10)`` (the first 10 are kept),
``posedirs (V, 3, 135)``, ``J_regressor (16, V)`` (dense or sparse), ``weights (V, 16)``,
``kintree_table (2, 16)`` (row 0: parents, root stored as 2^32 - 1 or -1), ``f (F, 3)``;
optional ``tip_vertex_ids (5,)`` (thumb, index, middle, ring, pinky; for 778-vertex MANO files
without it, smplx's ids 744, 320, 443, 554, 671), ``hand_name``, ``hands_mean (45,)``
(kept for information only: the layer takes θ as given, θ = 0 is the flat hand).

MANO's mesh is open at the wrist; :func:`close_boundary_loops` fan-triangulates each hole
without adding vertices, giving the closed faces used for inside tests.
"""

from __future__ import annotations

import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse

NUM_JOINTS = 16
NUM_BETAS = 10
NUM_POSE_BASIS = 9 * (NUM_JOINTS - 1)
# smplx's fingertip vertex ids for the 778-vertex MANO mesh (thumb, index, middle, ring, pinky).
MANO_TIP_VERTEX_IDS = (744, 320, 443, 554, 671)
MANO_NUM_VERTICES = 778
_ROOT_PARENT_U32 = 4294967295


class HandModelError(ValueError):
    """A hand model file that is missing, unreadable or not in MANO layout."""


@dataclass
class HandModelData:
    """A hand model in MANO layout as float64 / int64 numpy arrays (no torch here)."""

    name: str  # "open" or the file's stem, e.g. "MANO_RIGHT"
    source: str  # the file it was read from
    v_template: np.ndarray  # (V, 3) rest vertices, metres
    shapedirs: np.ndarray  # (V, 3, 10) shape basis
    posedirs: np.ndarray  # (V, 3, 135) pose-corrective basis
    J_regressor: np.ndarray  # (16, V) dense joint regressor
    weights: np.ndarray  # (V, 16) skinning weights
    parents: np.ndarray  # (16,) parent of each joint, -1 for the root
    faces_open: np.ndarray  # (F, 3) faces as stored in the file
    faces: np.ndarray  # (F', 3) closed (holes fan-triangulated)
    tip_vertex_ids: np.ndarray  # (5,) thumb, index, middle, ring, pinky
    hands_mean: np.ndarray | None  # (45,) MANO's mean pose, NOT applied by the layer


class _ChumpyStandIn:
    """Stands in for any chumpy class while unpickling; keeps what the pickle gives it."""

    chumpy_class = "chumpy.?"

    def __new__(cls, *args: Any, **kw: Any) -> _ChumpyStandIn:
        obj = object.__new__(cls)
        obj.args = args
        obj.state = None
        return obj

    def __init__(self, *args: Any, **kw: Any) -> None:
        pass

    def __setstate__(self, state: Any) -> None:
        self.state = state

    def array(self) -> np.ndarray | None:
        """The ``x`` array of a plain ``Ch``, or None for a chumpy expression."""
        state = self.state
        if isinstance(state, tuple) and state and isinstance(state[0], dict):
            state = state[0]
        if isinstance(state, dict) and "x" in state:
            x = state["x"]
            return x.array() if isinstance(x, _ChumpyStandIn) else np.asarray(x)
        if self.args and not isinstance(self.args[0], _ChumpyStandIn):
            return np.asarray(self.args[0])
        return None


_BUILTIN_NAMES = {
    "set",
    "frozenset",
    "object",
    "dict",
    "list",
    "tuple",
    "slice",
    "complex",
    "bytearray",
    "bytes",
    "str",
    "int",
    "float",
    "bool",
}


class _MANOUnpickler(pickle.Unpickler):
    """Unpickler that needs no chumpy and loads only array-like classes."""

    _stand_ins: dict[str, type] = {}

    def find_class(self, module: str, name: str) -> Any:
        if module == "chumpy" or module.startswith("chumpy."):
            key = f"{module}.{name}"
            if key not in self._stand_ins:
                self._stand_ins[key] = type(name, (_ChumpyStandIn,), {"chumpy_class": key})
            return self._stand_ins[key]
        if module.startswith("scipy.sparse"):
            # Old pickles name private modules (scipy.sparse.csc); the classes live on the package.
            if hasattr(scipy.sparse, name):
                return getattr(scipy.sparse, name)
            return super().find_class(module, name)
        if module == "numpy" or module.startswith("numpy."):
            if module.startswith("numpy.core") and hasattr(np, "_core"):
                module = "numpy._core" + module[len("numpy.core") :]
            return super().find_class(module, name)
        if module in ("copy_reg", "copyreg") and name in ("_reconstructor", "__newobj__"):
            return super().find_class(module, name)
        if module in ("__builtin__", "builtins") and name in _BUILTIN_NAMES:
            return super().find_class(module, name)
        if module == "_codecs" and name == "encode":  # how protocol 2 stores py3 bytes
            return super().find_class(module, name)
        if module == "collections" and name == "OrderedDict":
            return super().find_class(module, name)
        raise pickle.UnpicklingError(f"refusing to load class {module}.{name}")


def _plain(value: Any, *, key: str, path: Path) -> Any:
    """Turn chumpy stand-ins and sparse matrices into numpy arrays."""
    if isinstance(value, _ChumpyStandIn):
        arr = value.array()
        if arr is None:
            raise HandModelError(
                f"{path}: key '{key}' is a chumpy expression ({value.chumpy_class}), "
                "not a plain array; re-save the file with plain arrays"
            )
        return arr
    if scipy.sparse.issparse(value):
        try:
            return np.asarray(value.toarray())
        except Exception as exc:  # an old pickle whose sparse internals do not match this scipy
            d = value.__dict__
            try:
                shape = d.get("_shape", d.get("shape"))
                rebuilt = type(value)((d["data"], d["indices"], d["indptr"]), shape=shape)
                return np.asarray(rebuilt.toarray())
            except Exception:
                raise HandModelError(f"{path}: cannot read sparse '{key}': {exc}") from None
    return value


def _read_pickle(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            data = _MANOUnpickler(fh, encoding="latin1").load()
    except Exception as exc:  # any failure to unpickle means the file is not a MANO pickle
        raise HandModelError(f"{path}: not a readable MANO pickle ({exc})") from None
    if not isinstance(data, dict):
        raise HandModelError(f"{path}: expected a dict of arrays, got {type(data).__name__}")
    # Values are converted when used (_array), so an unused exotic entry cannot break loading.
    return {str(k): v for k, v in data.items()}


def _read_npz(path: Path) -> dict[str, Any]:
    try:
        with np.load(path, allow_pickle=False) as npz:
            return {k: npz[k] for k in npz.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
        raise HandModelError(f"{path}: not a readable .npz ({exc})") from None


def _array(
    raw: dict[str, Any], key: str, *, path: Path, shape: tuple[int | None, ...], kind: str = "f"
) -> np.ndarray:
    """Fetch ``raw[key]`` as an array of the given shape (None = any size) and dtype kind."""
    if key not in raw:
        raise HandModelError(f"{path}: missing key '{key}'")
    value = _plain(raw[key], key=key, path=path)
    try:
        arr = np.asarray(value)
    except Exception as exc:
        raise HandModelError(f"{path}: key '{key}' is not an array ({exc})") from None
    if arr.dtype.kind not in "fiub":
        raise HandModelError(f"{path}: key '{key}' has non-numeric dtype {arr.dtype}")
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise HandModelError(f"{path}: key '{key}' has shape {arr.shape}, expected {want}")
    if not np.all(np.isfinite(arr)):
        raise HandModelError(f"{path}: key '{key}' has non-finite values")
    return arr.astype(np.float64 if kind == "f" else np.int64)


def close_boundary_loops(faces: np.ndarray) -> np.ndarray:
    """Close every hole of an oriented triangle mesh by fan triangulation (no new vertices).

    faces: (F, 3) int, consistently oriented, every edge shared by at most two faces.
    Returns (F + Σ (n_loop - 2), 3) int64: the input faces followed by the caps, oriented
    like their neighbours (each boundary edge a->b is used as b->a by the cap).
    Raises ValueError for non-manifold edges or a boundary that touches itself at a vertex.
    """
    faces = np.asarray(faces, dtype=np.int64)
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    undirected = np.sort(directed, axis=1)
    _, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    if np.any(counts > 2):
        raise ValueError(f"{int(np.sum(counts > 2))} edges are shared by more than two faces")
    boundary = directed[counts[inverse] == 1]
    if len(boundary) == 0:
        return faces
    successor: dict[int, int] = {}
    for a, b in boundary.tolist():
        if a in successor:
            raise ValueError(f"boundary touches itself at vertex {a}; cannot fan-fill")
        successor[a] = b
    caps = []
    unvisited = set(successor)
    while unvisited:
        start = min(unvisited)
        loop = [start]
        unvisited.discard(start)
        nxt = successor[start]
        while nxt != start:
            if nxt not in unvisited:
                raise ValueError(f"boundary at vertex {nxt} does not form a simple loop")
            loop.append(nxt)
            unvisited.discard(nxt)
            nxt = successor[nxt]
        # Triangle (l0, l_{i+1}, l_i) traverses boundary edge l_i -> l_{i+1} backwards.
        for i in range(1, len(loop) - 1):
            caps.append((loop[0], loop[i + 1], loop[i]))
    return np.concatenate([faces, np.asarray(caps, dtype=np.int64).reshape(-1, 3)], axis=0)


def read_hand_file(path: str | Path, *, name: str | None = None) -> HandModelData:
    """Read and validate a MANO-format ``.pkl`` or ``.npz`` hand model.

    path: the file. name: the model's name (default: the ``hand_name`` key, else the stem).
    Raises HandModelError naming the file and the problem for a missing file, a file that
    is not a pickle / npz, a missing key or a wrong shape.
    """
    path = Path(path)
    if not path.is_file():
        raise HandModelError(f"{path}: no such hand model file")
    suffix = path.suffix.lower()
    if suffix == ".pkl":
        raw = _read_pickle(path)
    elif suffix == ".npz":
        raw = _read_npz(path)
    else:
        raise HandModelError(
            f"{path}: unknown hand model format '{suffix}' (expected .pkl or .npz)"
        )

    v_template = _array(raw, "v_template", path=path, shape=(None, 3))
    V = v_template.shape[0]
    if V < 4:
        raise HandModelError(f"{path}: v_template has only {V} vertices")
    shapedirs = _array(raw, "shapedirs", path=path, shape=(V, 3, None))
    if shapedirs.shape[2] < NUM_BETAS:
        raise HandModelError(
            f"{path}: shapedirs has {shapedirs.shape[2]} components, need at least {NUM_BETAS}"
        )
    shapedirs = shapedirs[:, :, :NUM_BETAS]
    posedirs = _array(raw, "posedirs", path=path, shape=(V, 3, NUM_POSE_BASIS))
    J_regressor = _array(raw, "J_regressor", path=path, shape=(NUM_JOINTS, V))
    weights = _array(raw, "weights", path=path, shape=(V, NUM_JOINTS))
    if np.any(np.abs(weights.sum(axis=1) - 1.0) > 1e-3) or np.any(weights < -1e-6):
        raise HandModelError(f"{path}: skinning weights must be >= 0 with rows summing to 1")
    kintree = _array(raw, "kintree_table", path=path, shape=(2, NUM_JOINTS), kind="i")
    parents = kintree[0].copy()
    parents[(parents == _ROOT_PARENT_U32) | (parents < 0)] = -1
    if parents[0] != -1 or np.any(parents[1:] < 0) or np.any(parents[1:] >= np.arange(1, 16)):
        raise HandModelError(
            f"{path}: kintree_table must have joint 0 as root and parents before children, "
            f"got parents {parents.tolist()}"
        )
    faces_open = _array(raw, "f", path=path, shape=(None, 3), kind="i")
    if len(faces_open) == 0 or faces_open.min() < 0 or faces_open.max() >= V:
        raise HandModelError(f"{path}: faces 'f' must index the {V} vertices")
    if "tip_vertex_ids" in raw:
        tips = _array(raw, "tip_vertex_ids", path=path, shape=(5,), kind="i")
    elif V == MANO_NUM_VERTICES:
        tips = np.asarray(MANO_TIP_VERTEX_IDS, dtype=np.int64)
    else:
        raise HandModelError(
            f"{path}: no 'tip_vertex_ids' and not a {MANO_NUM_VERTICES}-vertex MANO mesh"
        )
    if tips.min() < 0 or tips.max() >= V:
        raise HandModelError(f"{path}: tip_vertex_ids must index the {V} vertices")
    hands_mean = None
    if "hands_mean" in raw:
        hands_mean = _array(raw, "hands_mean", path=path, shape=(NUM_POSE_BASIS // 3,))
    try:
        faces = close_boundary_loops(faces_open)
    except ValueError as exc:
        raise HandModelError(f"{path}: cannot close the mesh: {exc}") from None
    if name is None:
        name = str(np.asarray(raw["hand_name"])) if "hand_name" in raw else path.stem
    return HandModelData(
        name=name,
        source=str(path),
        v_template=v_template,
        shapedirs=shapedirs,
        posedirs=posedirs,
        J_regressor=J_regressor,
        weights=weights,
        parents=parents,
        faces_open=faces_open,
        faces=faces,
        tip_vertex_ids=tips,
        hands_mean=hands_mean,
    )
