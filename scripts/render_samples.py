"""PNG pictures of dataset samples: cloud (object / table), annotated hand, depth image.

    python scripts/render_samples.py --root data/built/tiny --out outputs/samples \
        [--count 4 | --indices 0 5 9]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_writable_dir, fail, main_wrapper


@main_wrapper("render_samples.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--root", required=True, help="a built dataset folder")
    parser.add_argument("--out", required=True, help="folder for the PNGs")
    parser.add_argument("--indices", type=int, nargs="*", help="sample rows to draw")
    parser.add_argument("--count", type=int, default=4, help="else draw this many, spread evenly")
    args = parser.parse_args(argv)
    if not Path(args.root).is_dir():
        fail(f"--root {args.root} is not a folder")
    check_writable_dir(args.out)
    import numpy as np

    from s2hgrasp.data.storage import open_dataset
    from s2hgrasp.hand import load_hand
    from s2hgrasp.objects import iter_objects
    from s2hgrasp.viz.sample_view import render_sample_pictures

    store = open_dataset(args.root)
    cfg = store.index["config"]
    n = len(store)
    if n == 0:
        fail(f"{args.root} holds no samples")
    indices = args.indices or np.linspace(0, n - 1, min(args.count, n)).astype(int).tolist()
    wanted = {store.object_ids[int(store.fields["object_index"][i])] for i in indices if 0 <= i < n}
    objects = [o for o in iter_objects(cfg["objects"]) if o.object_id in wanted]
    hand = load_hand(cfg["hand"])
    pictures = render_sample_pictures(
        root=args.root, indices=indices, out_dir=args.out, objects=objects, hand=hand
    )
    for p in pictures:
        print(p.path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
