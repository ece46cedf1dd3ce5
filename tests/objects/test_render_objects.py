"""scripts/render_objects.py: a contact sheet with one drawn tile per category; clean errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

from s2hgrasp.objects import CATEGORIES, make_object
from s2hgrasp.viz.objects_sheet import object_caption

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "render_objects.py"
CAPTION_PX = 22  # the caption strip under each tile (s2hgrasp.viz.render.contact_sheet)


def test_contact_sheet_has_a_drawn_tile_per_category(tmp_path: Path) -> None:
    out = tmp_path / "sheet.png"
    tile, columns = 64, 6
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(out), "--seeds", "0", "--tile-px", str(tile)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    image = np.asarray(Image.open(out).convert("RGB"))
    rows = -(-len(CATEGORIES) // columns)
    assert image.shape == (rows * (tile + CAPTION_PX), columns * tile, 3)
    for i in range(len(CATEGORIES)):
        r, c = divmod(i, columns)
        cell = image[
            r * (tile + CAPTION_PX) : r * (tile + CAPTION_PX) + tile, c * tile : (c + 1) * tile
        ]
        drawn = (cell.astype(int).sum(axis=2) < 600).mean()
        assert drawn > 0.02, f"tile {i} ({CATEGORIES[i]}) is empty"


def test_caption_gives_size_in_cm() -> None:
    obj = make_object("mug", 0)
    x, y, z = obj.extents * 100
    assert object_caption(obj) == f"mug_0000  {x:.1f} x {y:.1f} x {z:.1f} cm"


def test_bad_seeds_exit_nonzero_with_one_line(tmp_path: Path) -> None:
    run = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(tmp_path / "x.png"), "--seeds", "3-1"],
        capture_output=True,
        text=True,
    )
    assert run.returncode != 0
    lines = [ln for ln in run.stderr.splitlines() if ln.startswith("render_objects.py: error: ")]
    assert len(lines) == 1 and "Traceback" not in run.stderr
    assert not (tmp_path / "x.png").exists()
