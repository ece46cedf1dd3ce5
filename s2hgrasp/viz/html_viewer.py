"""A self-contained interactive 3-D viewer as one HTML file: no server, no CDN, no internet.

The page carries its scene as JSON inside a ``<script type="application/json">`` block and a
small renderer written for this project on the 2-D canvas: perspective projection, flat-shaded
triangles sorted back to front (painter's algorithm) with back faces of closed meshes culled,
and points drawn as depth-sized dots. Drag to rotate about the scene centre, shift-drag or
right-drag to pan, wheel to zoom, double-click to return to the first view; one checkbox per
item toggles it. It opens in any browser from the local disk, offline.

Coordinates are whatever the caller passes (here: camera frame, OpenCV axes, metres). The
first view is the one of a camera at ``eye`` looking at the scene centre, with ``up`` pointing
up on screen; for a camera-frame scene the defaults put the viewer at the sensor.
"""

from __future__ import annotations

import dataclasses
import html
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from s2hgrasp.io import atomic_write_text

__all__ = ["ViewerMesh", "ViewerPoints", "viewer_html", "write_viewer"]

Color = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class ViewerPoints:
    """points: (N, 3) float; color: RGB in [0, 1]; radius: dot radius in scene units."""

    name: str
    points: np.ndarray
    color: Color = (0.5, 0.5, 0.5)
    radius: float = 0.0015


@dataclasses.dataclass(frozen=True)
class ViewerMesh:
    """vertices: (V, 3) float; faces: (F, 3) int; closed: cull back faces (outward winding)."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    color: Color = (0.93, 0.75, 0.62)
    closed: bool = True


def _round(values: np.ndarray, decimals: int) -> list:
    return np.round(np.asarray(values, dtype=np.float64), decimals).reshape(-1).tolist()


def _hex(color: Color) -> str:
    r, g, b = (int(round(255 * min(max(float(c), 0.0), 1.0))) for c in color)
    return f"#{r:02x}{g:02x}{b:02x}"


def _payload(
    *,
    points: Sequence[ViewerPoints],
    meshes: Sequence[ViewerMesh],
    eye: Sequence[float],
    up: Sequence[float],
    decimals: int,
) -> dict:
    face_sets: list[np.ndarray] = []
    items = []
    for m in meshes:
        v = np.asarray(m.vertices, dtype=np.float64)
        f = np.asarray(m.faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"mesh {m.name!r}: need (V, 3) vertices and (F, 3) faces")
        if len(f) and (f.min() < 0 or f.max() >= len(v)):
            raise ValueError(f"mesh {m.name!r}: face indices outside 0..{len(v) - 1}")
        # Meshes of one topology (all hands) share one face list in the file.
        ref = next((i for i, s in enumerate(face_sets) if np.array_equal(s, f)), None)
        if ref is None:
            face_sets.append(f)
            ref = len(face_sets) - 1
        items.append(
            {
                "kind": "mesh",
                "name": m.name,
                "color": _hex(m.color),
                "closed": bool(m.closed),
                "vertices": _round(v, decimals),
                "faces": ref,
            }
        )
    for p in points:
        pts = np.asarray(p.points, dtype=np.float64).reshape(-1, 3)
        items.append(
            {
                "kind": "points",
                "name": p.name,
                "color": _hex(p.color),
                "radius": float(p.radius),
                "vertices": _round(pts, decimals),
            }
        )
    every = [np.asarray(m.vertices, dtype=np.float64).reshape(-1, 3) for m in meshes]
    every += [np.asarray(p.points, dtype=np.float64).reshape(-1, 3) for p in points]
    every = [a for a in every if len(a)]
    if not every:
        raise ValueError("viewer: nothing to show (no points and no meshes)")
    allv = np.concatenate(every)
    if not np.isfinite(allv).all():
        raise ValueError("viewer: coordinates must be finite")
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    return {
        "items": items,
        "face_sets": [s.reshape(-1).tolist() for s in face_sets],
        "center": _round(0.5 * (lo + hi), 6),
        "radius": max(float(np.linalg.norm(hi - lo)) / 2.0, 1e-3),
        "eye": [float(x) for x in eye],
        "up": [float(x) for x in up],
    }


_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>__TITLE__</title>
<style>
  html, body { margin: 0; height: 100%; background: #fff; font: 13px sans-serif; }
  #view { display: block; width: 100%; height: 100%; cursor: grab; }
  #panel { position: absolute; top: 8px; left: 8px; background: rgba(255,255,255,0.85);
           padding: 6px 10px; border: 1px solid #ccc; border-radius: 4px; max-height: 90%;
           overflow: auto; }
  #panel label { display: block; white-space: nowrap; }
  .swatch { display: inline-block; width: 10px; height: 10px; margin-right: 4px; }
  #help { color: #666; margin-top: 4px; }
</style>
</head>
<body>
<canvas id="view"></canvas>
<div id="panel"><b>__TITLE__</b><div id="items"></div>
<div id="help">drag: rotate &middot; shift/right-drag: pan &middot; wheel: zoom
&middot; double-click: reset</div></div>
<script type="application/json" id="scene-data">__DATA__</script>
<script>
"use strict";
const scene = JSON.parse(document.getElementById("scene-data").textContent);
const canvas = document.getElementById("view");
const ctx = canvas.getContext("2d");
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                         a[0] * b[1] - a[1] * b[0]];
const unit = (a) => {
  const n = Math.hypot(a[0], a[1], a[2]) || 1;
  return [a[0] / n, a[1] / n, a[2] / n];
};
function rgb(hex) { return [1, 3, 5].map((i) => parseInt(hex.substr(i, 2), 16)); }

// View: camera-space p' = R (p - target) + [0, 0, dist]; rows of R are the screen axes
// (x right, y down, z into the screen), so the renderer is an OpenCV-style pinhole camera.
let R, target, dist;
function reset() {
  target = scene.center.slice();
  let fwd = sub(target, scene.eye);
  dist = Math.hypot(fwd[0], fwd[1], fwd[2]);
  if (dist < 1e-6) { fwd = [0, 0, 1]; dist = 3 * scene.radius; }
  const z = unit(fwd);
  let x = cross(z, scene.up);
  if (Math.hypot(x[0], x[1], x[2]) < 1e-6) x = cross(z, [1, 0, 0]);
  x = unit(x);
  const y = cross(z, x);
  R = [x, y, z];
  dist = Math.max(dist, 1.2 * scene.radius);
}
function rotate(axis, angle) {  // rotate the view about a camera-space axis
  const c = Math.cos(angle), s = Math.sin(angle), [u, v, w] = axis;
  const M = [[c + u * u * (1 - c), u * v * (1 - c) - w * s, u * w * (1 - c) + v * s],
             [v * u * (1 - c) + w * s, c + v * v * (1 - c), v * w * (1 - c) - u * s],
             [w * u * (1 - c) - v * s, w * v * (1 - c) + u * s, c + w * w * (1 - c)]];
  R = M.map((row) => [0, 1, 2].map((j) => row[0] * R[0][j] + row[1] * R[1][j] + row[2] * R[2][j]));
}
reset();

const visible = scene.items.map(() => true);
const list = document.getElementById("items");
scene.items.forEach((item, i) => {
  const label = document.createElement("label");
  const box = document.createElement("input");
  box.type = "checkbox"; box.checked = true;
  box.onchange = () => { visible[i] = box.checked; draw(); };
  const sw = document.createElement("span");
  sw.className = "swatch"; sw.style.background = item.color;
  label.append(box, sw, document.createTextNode(item.name));
  list.append(label);
});

function draw() {
  const dpr = window.devicePixelRatio || 1;
  const W = canvas.clientWidth, H = canvas.clientHeight;
  if (canvas.width !== Math.round(W * dpr) || canvas.height !== Math.round(H * dpr)) {
    canvas.width = Math.round(W * dpr); canvas.height = Math.round(H * dpr);
  }
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  ctx.fillStyle = "#ffffff"; ctx.fillRect(0, 0, W, H);
  const f = 0.5 * Math.min(W, H) / Math.tan(0.5 * 0.6);  // about 34 degrees field of view
  const near = 1e-3;
  const light = unit([0.3, -0.5, -1.0]);
  const prims = [];
  scene.items.forEach((item, i) => {
    if (!visible[i]) return;
    const v = item.vertices, n = v.length / 3;
    const cam = new Float64Array(v.length);
    for (let k = 0; k < n; k++) {
      const p = [v[3 * k] - target[0], v[3 * k + 1] - target[1], v[3 * k + 2] - target[2]];
      cam[3 * k] = dot(R[0], p);
      cam[3 * k + 1] = dot(R[1], p);
      cam[3 * k + 2] = dot(R[2], p) + dist;
    }
    const base = rgb(item.color);
    if (item.kind === "points") {
      for (let k = 0; k < n; k++) {
        const z = cam[3 * k + 2];
        if (z <= near) continue;
        const pts = [cam[3 * k], cam[3 * k + 1], z];
        prims.push({ z: z, pts: pts, r: item.radius, color: item.color });
      }
      return;
    }
    const F = scene.face_sets[item.faces];
    for (let t = 0; t < F.length; t += 3) {
      const a = 3 * F[t], b = 3 * F[t + 1], c = 3 * F[t + 2];
      const za = cam[a + 2], zb = cam[b + 2], zc = cam[c + 2];
      if (za <= near || zb <= near || zc <= near) continue;
      const A = [cam[a], cam[a + 1], za], B = [cam[b], cam[b + 1], zb];
      const C = [cam[c], cam[c + 1], zc];
      const nrm = unit(cross(sub(B, A), sub(C, A)));
      if (item.closed && dot(nrm, A) > 0) continue;  // faces away from the eye
      const shade = 0.35 + 0.65 * Math.abs(dot(nrm, light));
      const col = "rgb(" + base.map((x) => Math.round(x * shade)).join(",") + ")";
      prims.push({ z: (za + zb + zc) / 3, tri: [A, B, C], color: col });
    }
  });
  prims.sort((p, q) => q.z - p.z);
  const cx = W / 2, cy = H / 2;
  for (const p of prims) {
    ctx.fillStyle = p.color;
    if (p.tri) {
      ctx.beginPath();
      for (let j = 0; j < 3; j++) {
        const P = p.tri[j], sx = cx + f * P[0] / P[2], sy = cy + f * P[1] / P[2];
        if (j === 0) ctx.moveTo(sx, sy); else ctx.lineTo(sx, sy);
      }
      ctx.closePath(); ctx.fill();
      ctx.strokeStyle = p.color; ctx.lineWidth = 0.5; ctx.stroke();  // hide seams
    } else {
      const P = p.pts, s = Math.max(1, f * p.r / P[2]);
      ctx.fillRect(cx + f * P[0] / P[2] - s, cy + f * P[1] / P[2] - s, 2 * s, 2 * s);
    }
  }
}

let drag = null, pending = false;
function redraw() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(() => { pending = false; draw(); });
}
canvas.addEventListener("contextmenu", (e) => e.preventDefault());
canvas.addEventListener("mousedown", (e) => {
  drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 };
});
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", (e) => {
  if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) {
    const s = dist / (0.5 * Math.min(canvas.clientWidth, canvas.clientHeight) / Math.tan(0.3));
    for (let j = 0; j < 3; j++) target[j] -= s * (dx * R[0][j] + dy * R[1][j]);
  } else {
    if (dx) rotate([0, 1, 0], -0.01 * dx);
    if (dy) rotate([1, 0, 0], 0.01 * dy);
  }
  redraw();
});
canvas.addEventListener("wheel", (e) => {
  e.preventDefault();
  dist = Math.max(0.02 * scene.radius, dist * Math.exp(0.001 * e.deltaY));
  redraw();
}, { passive: false });
canvas.addEventListener("dblclick", () => { reset(); redraw(); });
window.addEventListener("resize", redraw);
draw();
</script>
</body>
</html>
"""


def viewer_html(
    *,
    title: str,
    points: Sequence[ViewerPoints] = (),
    meshes: Sequence[ViewerMesh] = (),
    eye: Sequence[float] = (0.0, 0.0, 0.0),
    up: Sequence[float] = (0.0, -1.0, 0.0),
    decimals: int = 4,
) -> str:
    """The page as a string. eye / up: the first view (defaults: an OpenCV camera at 0)."""
    data = _payload(points=points, meshes=meshes, eye=eye, up=up, decimals=decimals)
    text = json.dumps(data, separators=(",", ":"))
    text = text.replace("</", "<\\/")  # the JSON must not close its <script> element
    head, tail = _PAGE.split("__DATA__")
    title = html.escape(title)
    return head.replace("__TITLE__", title) + text + tail.replace("__TITLE__", title)


def write_viewer(
    path: str | Path,
    *,
    title: str,
    points: Sequence[ViewerPoints] = (),
    meshes: Sequence[ViewerMesh] = (),
    eye: Sequence[float] = (0.0, 0.0, 0.0),
    up: Sequence[float] = (0.0, -1.0, 0.0),
) -> Path:
    """Write ``viewer_html(...)`` to ``path`` atomically; returns the path."""
    path = Path(path)
    atomic_write_text(path, viewer_html(title=title, points=points, meshes=meshes, eye=eye, up=up))
    return path
