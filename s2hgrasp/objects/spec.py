"""Object specs: one string that names a set of objects, as configs and CLIs write it.

Grammar:
- ``procedural:CATS:SEEDS`` — CATS is ``all`` or comma-separated names from ``CATEGORIES``;
  SEEDS is comma-separated non-negative integers or inclusive ranges ``a-b``
  (``procedural:all:0-4``, ``procedural:mug,cup:0,1,7``). Objects come category-major in the
  order written (``all`` = library order), seeds in the order written, duplicates dropped.
- ``folder:PATH`` or a bare ``PATH`` — every mesh in a folder (``load_mesh_folder``); a suffix
  ``:units=mm`` (or ``m``, ``cm``) gives the files' length unit, e.g. ``folder:scans:units=mm``.

A spec that does not parse raises ``ValueError`` with a one-line message, before any object is
built.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from s2hgrasp.objects.folder import UNITS, load_mesh_folder
from s2hgrasp.objects.library import CATEGORIES, make_object
from s2hgrasp.objects.mesh import ObjectMesh

_MAX_SEED = 1_000_000


@dataclass(frozen=True)
class ObjectSpec:
    """A parsed spec: either procedural (categories x seeds) or a mesh folder."""

    kind: str  # "procedural" | "folder"
    categories: tuple[str, ...] = ()
    seeds: tuple[int, ...] = ()
    folder: Path | None = None
    units: str = "m"


def parse_seeds(text: str) -> tuple[int, ...]:
    """``"0-4"`` -> (0, 1, 2, 3, 4); ``"0,1,7"`` -> (0, 1, 7); ``"2,0-1"`` -> (2, 0, 1)."""
    seeds: list[int] = []
    for item in text.split(","):
        item = item.strip()
        lo_text, dash, hi_text = item.partition("-")
        try:
            lo = int(lo_text)
            hi = int(hi_text) if dash else lo
        except ValueError:
            raise ValueError(f"bad seed {item!r} in {text!r}: use integers or ranges a-b") from None
        if lo < 0 or hi < lo or hi >= _MAX_SEED:
            raise ValueError(f"bad seed range {item!r} in {text!r}: need 0 <= a <= b < {_MAX_SEED}")
        seeds.extend(s for s in range(lo, hi + 1) if s not in seeds)
    return tuple(seeds)


def _parse_categories(text: str) -> tuple[str, ...]:
    if text.strip() == "all":
        return CATEGORIES
    names = [n.strip() for n in text.split(",")]
    unknown = [n for n in names if n not in CATEGORIES]
    if unknown or not names:
        raise ValueError(
            f"unknown object categor{'y' if len(unknown) == 1 else 'ies'} "
            f"{', '.join(repr(n) for n in unknown)}; known: all, {', '.join(CATEGORIES)}"
        )
    return tuple(dict.fromkeys(names))


def parse_object_spec(spec: str) -> ObjectSpec:
    """Parse an object spec string (grammar in the module docstring)."""
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"empty object spec {spec!r}")
    spec = spec.strip()
    if spec.startswith("procedural:"):
        parts = spec.split(":")
        if len(parts) != 3 or not parts[1] or not parts[2]:
            raise ValueError(f"bad object spec {spec!r}: expected procedural:CATEGORIES:SEEDS")
        return ObjectSpec(
            kind="procedural", categories=_parse_categories(parts[1]), seeds=parse_seeds(parts[2])
        )
    path_text = spec.removeprefix("folder:")
    units = "m"
    head, sep, tail = path_text.rpartition(":units=")
    if sep:
        path_text, units = head, tail
        if units not in UNITS:
            raise ValueError(f"bad units {units!r} in object spec {spec!r}: use one of {UNITS}")
    folder = Path(path_text).expanduser()
    if not folder.is_dir():
        raise ValueError(
            f"object spec {spec!r} is neither procedural:CATEGORIES:SEEDS nor an existing folder"
        )
    return ObjectSpec(kind="folder", folder=folder, units=units)


def iter_objects(spec: str, *, units: str | None = None) -> Iterator[ObjectMesh]:
    """Yield the objects a spec names (procedural: built lazily, one at a time).

    units: overrides the spec's ``:units=`` for a folder spec; ignored for procedural specs.
    The spec is parsed immediately, so a bad one raises here, not at the first ``next``.
    """
    parsed = parse_object_spec(spec)
    if parsed.kind == "procedural":
        return (make_object(c, s) for c in parsed.categories for s in parsed.seeds)
    if units is not None and units not in UNITS:
        raise ValueError(f"bad units {units!r}: use one of {UNITS}")
    assert parsed.folder is not None
    return iter(load_mesh_folder(parsed.folder, units=units or parsed.units))
