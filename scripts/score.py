"""Score one grasp: a hand mesh file against an object mesh file (the metric protocol).

    python scripts/score.py HAND_MESH OBJECT_MESH [--gravity GX,GY,GZ] [--plane A,B,C,D] --json

Both meshes in one frame, metres, watertight (small holes are repaired by trimesh). With
``--json`` one JSON object is printed; otherwise one ``name: value`` line per metric.
Bad input exits with status 2 and a one-line reason on stderr, among it meshes that are
not in metres: an object whose bounding-box diagonal exceeds 1 m or a hand whose diagonal
exceeds 0.5 m (``s2hgrasp.metrics.check_metres``). The same mesh given as hand and object
is scored, with a warning on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from s2hgrasp.cli import fail, main_wrapper


def _floats(text: str, count: int, name: str) -> list[float]:
    try:
        values = [float(t) for t in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count:
        fail(f"--{name} needs {count} comma-separated numbers, got {text!r}")
    return values


@main_wrapper("score.py", extra=(TypeError, RuntimeError))
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("hand_mesh", help="closed hand mesh file (.obj, .ply, .stl, ...)")
    parser.add_argument("object_mesh", help="watertight object mesh file")
    parser.add_argument("--gravity", help="GX,GY,GZ in m/s² (default -9.8 x plane normal, or -z)")
    parser.add_argument("--plane", help="table plane A,B,C,D: Ax+By+Cz+D=0, normal up")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    # everything that needs no heavy import first
    gravity = _floats(args.gravity, 3, "gravity") if args.gravity else None
    plane = _floats(args.plane, 4, "plane") if args.plane else None
    for path, what in ((args.hand_mesh, "hand mesh"), (args.object_mesh, "object mesh")):
        if not Path(path).is_file():
            fail(f"{what} file not found: {path}")

    import numpy as np

    from s2hgrasp.metrics import check_metres, load_watertight_mesh, score_grasp
    from s2hgrasp.metrics.scorer import HAND_MAX_DIAGONAL_M, OBJECT_MAX_DIAGONAL_M

    hand = load_watertight_mesh(args.hand_mesh, what="hand mesh")
    obj = load_watertight_mesh(args.object_mesh, what="object mesh")
    check_metres(
        vertices=hand.vertices,
        max_diagonal_m=HAND_MAX_DIAGONAL_M,
        what=f"hand mesh {args.hand_mesh}",
    )
    check_metres(
        vertices=obj.vertices,
        max_diagonal_m=OBJECT_MAX_DIAGONAL_M,
        what=f"object mesh {args.object_mesh}",
    )
    if hand.vertices.shape == obj.vertices.shape and np.allclose(
        hand.vertices, obj.vertices, rtol=0.0, atol=1e-9
    ):
        print(
            "score.py: warning: the hand and object meshes have the same vertices"
            " (the same mesh twice?); scoring it against itself",
            file=sys.stderr,
        )
    result = score_grasp(
        hand_vertices=hand.vertices,
        hand_faces=hand.faces,
        obj=obj,
        gravity=gravity,
        plane=plane,
    ).to_dict()
    result.pop("fingers_in_contact")  # needs per-vertex finger labels, which a mesh file lacks
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
