"""Pictures of dataset samples: the cloud (object / table coloured), the annotated hand, and the
view's own depth image, side by side in one PNG (headless, matplotlib Agg).

The depth image is not stored in the dataset; it is cast again from the sample's camera with
the scene's geometry (object mesh placed by ``inverse(extrinsic) @ object_pose``, table slab),
which reproduces the image the cloud was sampled from (noise excepted).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

from s2hgrasp.data.dataset import S2HGDataset, Sample  # noqa: E402
from s2hgrasp.scenes.cameras import CameraIntrinsics  # noqa: E402
from s2hgrasp.scenes.raycast import SceneRaycaster  # noqa: E402
from s2hgrasp.viz import save_figure  # noqa: E402

__all__ = ["SamplePicture", "render_sample_pictures", "sample_depth", "sample_figure"]

OBJECT_COLOUR = "#d95f02"
TABLE_COLOUR = "#7f7f7f"
HAND_COLOUR = "#1b9e77"


def sample_depth(
    *,
    sample: Sample,
    vertices: np.ndarray,
    faces: np.ndarray,
    table_size: float,
    width: int,
    height: int,
) -> np.ndarray:
    """Cast the sample's depth image again. vertices: (V, 3) object frame. Returns (H, W)."""
    E = sample.extrinsic.double().numpy()
    pose = sample.object_pose.double().numpy()
    world = np.linalg.inv(E) @ pose  # object → world
    caster = SceneRaycaster(
        object_vertices=vertices @ world[:3, :3].T + world[:3, 3],
        object_faces=faces,
        table_size=table_size,
    )
    K = sample.K.double().numpy()
    intr = CameraIntrinsics(
        width=width, height=height, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2]
    )
    return caster.render(intrinsics=intr, extrinsic=E).depth


def sample_figure(
    *,
    points: np.ndarray,
    labels: np.ndarray,
    hand_vertices: np.ndarray,
    hand_faces: np.ndarray,
    depth: np.ndarray,
    title: str,
) -> plt.Figure:
    """Two panels: the camera-frame cloud with the hand mesh, and the depth image.

    points: (N, 3) camera frame; labels: (N,) 1 object / 0 table; hand_vertices: (V, 3)
    camera frame; hand_faces: (F, 3); depth: (H, W) metres, inf where nothing was hit.
    """
    fig = plt.figure(figsize=(12, 5.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")

    # Plot in a frame with z up for readability: camera (x, z, -y).
    def view(p: np.ndarray) -> np.ndarray:
        return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)

    obj, tab = view(points[labels == 1]), view(points[labels == 0])
    hv = view(hand_vertices)
    allp = np.concatenate([obj, hv])
    centre, half = allp.mean(axis=0), 0.6 * np.ptp(allp, axis=0).max()
    tab = tab[np.all(np.abs(tab - centre) <= half, axis=1)]  # 3-D axes do not clip scatters
    ax.scatter(*tab.T, s=1, c=TABLE_COLOUR, alpha=0.5, label="table")
    ax.scatter(*obj.T, s=2, c=OBJECT_COLOUR, label="object")
    ax.add_collection3d(
        Poly3DCollection(hv[hand_faces], facecolor=HAND_COLOUR, edgecolor="none", alpha=0.45)
    )
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, strict=True):
        setter(c - half, c + half)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z, forward (m)")
    ax.set_zlabel("-y, up (m)")
    ax.view_init(elev=15, azim=-90)
    ax.legend(loc="upper left", markerscale=5)
    ax.set_title("cloud (camera frame) + annotated hand")
    ax2 = fig.add_subplot(1, 2, 2)
    shown = np.where(np.isfinite(depth), depth, np.nan)
    im = ax2.imshow(shown, cmap="viridis")
    fig.colorbar(im, ax=ax2, fraction=0.035, label="depth (m)")
    ax2.set_title("depth image of this camera")
    ax2.set_axis_off()
    fig.suptitle(title)
    fig.tight_layout()
    return fig


@dataclasses.dataclass(frozen=True)
class SamplePicture:
    """A written picture: sample index and PNG path."""

    index: int
    path: Path


def render_sample_pictures(
    *,
    root: str | Path,
    indices: Sequence[int],
    out_dir: str | Path,
    objects: Sequence,
    hand: torch.nn.Module,
) -> list[SamplePicture]:
    """Write ``out_dir/sample_<index>.png`` for each dataset row in ``indices``.

    objects: the dataset's ObjectMesh sequence (matched by ``object_id``); hand: its hand layer.
    """
    ds = S2HGDataset(root=root)
    by_id = {o.object_id: o for o in objects}
    cfg = ds.store.index.get("config", {})
    cams = cfg.get("cameras", {"width": 640, "height": 480})
    table_size = float(cfg.get("table_size", 1.2))
    faces = hand.faces.cpu().numpy()
    out = []
    for i in indices:
        if not 0 <= i < len(ds):
            raise ValueError(f"sample {i} out of range for {len(ds)} samples")
        s = ds[i]
        if s.object_id not in by_id:
            raise ValueError(f"object {s.object_id} of sample {i} is not in the given objects")
        obj = by_id[s.object_id]
        depth = sample_depth(
            sample=s,
            vertices=obj.vertices,
            faces=obj.faces,
            table_size=table_size,
            width=int(cams["width"]),
            height=int(cams["height"]),
        )
        with torch.no_grad():
            hv = hand.forward_vector(s.hand[None].to(hand.dtype)).vertices[0].double().numpy()
        fig = sample_figure(
            points=s.points.numpy(),
            labels=s.point_labels.numpy(),
            hand_vertices=hv,
            hand_faces=faces,
            depth=depth,
            title=f"sample {i}: {s.object_id}, pose {s.pose_id}, view {s.view_id}",
        )
        path = save_figure(fig, Path(out_dir) / f"sample_{i:06d}.png", dpi=90)
        out.append(SamplePicture(index=i, path=path))
    return out
