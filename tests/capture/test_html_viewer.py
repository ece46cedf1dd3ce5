"""The self-contained HTML viewer: no outside references, the scene embedded, and its renderer
run under node (when installed) against a hand-computed pinhole projection."""

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

from s2hgrasp.viz.html_viewer import ViewerMesh, ViewerPoints, viewer_html, write_viewer

HARNESS = Path(__file__).parent / "viewer_harness.js"
NODE = shutil.which("node")


def _embedded(page: str) -> dict:
    m = re.search(r'<script type="application/json" id="scene-data">(.*?)</script>', page, re.S)
    assert m is not None
    return json.loads(m.group(1))


def test_page_is_self_contained_and_embeds_the_scene():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    pts = np.random.default_rng(0).normal(size=(50, 3))
    page = viewer_html(
        title="t </script> & <b>",
        points=[ViewerPoints("cloud", pts)],
        meshes=[
            ViewerMesh("a", box.vertices, box.faces),
            ViewerMesh("b", box.vertices + 1, box.faces),
        ],
    )
    # Nothing fetched from anywhere: no URLs, no external scripts or stylesheets.
    assert "http://" not in page and "https://" not in page and "src=" not in page
    assert "<link" not in page
    assert page.count("</script>") == 2  # the title and the data cannot close a script early
    data = _embedded(page)
    assert len(data["items"]) == 3 and len(data["face_sets"]) == 1  # one shared face list
    mesh = data["items"][1]
    np.testing.assert_allclose(np.reshape(mesh["vertices"], (-1, 3)), box.vertices + 1, atol=1e-4)
    np.testing.assert_array_equal(np.reshape(data["face_sets"][mesh["faces"]], (-1, 3)), box.faces)
    np.testing.assert_allclose(np.reshape(data["items"][2]["vertices"], (-1, 3)), pts, atol=1e-4)


def test_bad_meshes_are_refused():
    with pytest.raises(ValueError, match="face indices"):
        viewer_html(title="x", meshes=[ViewerMesh("m", np.zeros((3, 3)), np.array([[0, 1, 3]]))])
    with pytest.raises(ValueError, match="nothing to show"):
        viewer_html(title="x")
    with pytest.raises(ValueError, match="finite"):
        viewer_html(title="x", points=[ViewerPoints("p", np.array([[np.nan, 0, 1]]))])


@pytest.mark.skipif(NODE is None, reason="node is not installed")
def test_renderer_projects_like_a_pinhole_camera_and_responds_to_the_mouse(tmp_path):
    # Two points symmetric about the optical axis at 1 m, the viewer at the origin: the scene
    # centre is (0, 0, 1), so the first view is the identity camera at distance 1.
    pts = np.array([[-0.1, 0.0, 1.0], [0.1, 0.0, 1.0], [0.0, 0.1, 1.0]])
    up = np.array([[0.0, -0.1, 1.0]])  # camera y points down: this one is above the centre
    tet = trimesh.creation.icosphere(subdivisions=1, radius=0.02)
    page = write_viewer(
        tmp_path / "v.html",
        title="probe",
        points=[ViewerPoints("p", pts, radius=0.002), ViewerPoints("up", up, radius=0.004)],
        meshes=[ViewerMesh("ball", tet.vertices + [0, 0, 1.0], tet.faces)],
    )
    r = subprocess.run([NODE, str(HARNESS), str(page)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    first = out["first"]
    assert out["items"] == 3 and first["finite"]
    f = 0.5 * 600 / np.tan(0.3)  # the page's focal length for an 800×600 canvas
    rects = {round(w, 6): [] for _, _, w, _ in first["pointRects"]}
    for x, y, w, h in first["pointRects"]:
        rects[round(w, 6)].append((x + w / 2, y + h / 2))
    small, big = round(2 * f * 0.002, 6), round(2 * f * 0.004, 6)  # dot size = f·radius / z
    assert sorted(rects) == sorted([small, big])
    expected = sorted([(400 - 0.1 * f, 300.0), (400 + 0.1 * f, 300.0), (400.0, 300 + 0.1 * f)])
    np.testing.assert_allclose(sorted(rects[small]), expected, atol=1e-6)
    np.testing.assert_allclose(rects[big], [(400.0, 300 - 0.1 * f)], atol=1e-6)
    # A closed sphere shows about half its faces (back faces culled), never all, never none.
    assert 0.3 * len(tet.faces) < first["fills"] < 0.7 * len(tet.faces)
    assert out["afterDrag"]["pointRects"] != first["pointRects"]  # dragging rotates
    assert out["afterWheel"]["pointRects"] != out["afterDrag"]["pointRects"]  # the wheel zooms
    assert out["afterReset"]["pointRects"] == first["pointRects"]  # double-click resets
