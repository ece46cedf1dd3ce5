"""Small file helpers shared by every writer: atomic writes, so nothing is ever half-written,
and the ``--out`` folders that a tool owns (a marker file; ``--overwrite`` replaces only its own
outputs). Standard library only: scripts use it before their heavy imports."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    The temporary name keeps the final suffix (``x.npz`` -> ``.x.<rand>.tmp.npz``) so that
    writers which pick a format by extension (numpy, trimesh, PIL) still work.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp" + path.suffix
    )
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        # mkstemp creates files 0600; give the final file the usual umask-based mode.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp_path, 0o666 & ~umask)
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


class OutputFolderError(ValueError):
    """An ``--out`` folder a tool must not write into (as it is, or at all)."""


@dataclasses.dataclass(frozen=True)
class OutputFolder:
    """The files one tool writes into its ``--out`` folder, and the marker that says it did.

    A tool writes its marker file into every folder it fills. Into an existing, non-empty
    folder it writes only with ``overwrite``, and only when the folder is its own (the marker,
    or nothing but its own file names, as an older version left them); then it replaces its
    own outputs and leaves any other file alone.

    tool: the script's name in messages. marker: a hidden file name. patterns: regular
    expressions (full match) of the top-level names the tool writes, folders included.
    """

    tool: str
    marker: str
    patterns: tuple[str, ...]

    def owns(self, name: str) -> bool:
        """Whether the top-level entry ``name`` is one of this tool's outputs."""
        return name == self.marker or any(re.fullmatch(p, name) for p in self.patterns)

    def check(self, folder: str | Path, *, overwrite: bool) -> None:
        """Raise a one-line :class:`OutputFolderError` unless the tool may write ``folder``."""
        folder = Path(folder)
        if folder.exists() and not folder.is_dir():
            raise OutputFolderError(f"--out {folder} exists and is not a folder")
        if not folder.is_dir():
            return
        names = [p.name for p in folder.iterdir()]
        if not names:
            return
        if not overwrite:
            raise OutputFolderError(
                f"--out {folder} exists and is not empty; pass --overwrite to replace "
                f"the outputs of a previous {self.tool} run"
            )
        if self.marker not in names and not all(self.owns(n) for n in names):
            raise OutputFolderError(
                f"--out {folder} was not written by {self.tool} (no {self.marker} marker); "
                "--overwrite replaces only its own outputs: choose an empty or new folder"
            )

    def clear(self, folder: str | Path, *, keep: Iterable[str] = ()) -> list[Path]:
        """Delete this tool's outputs from ``folder`` (not the marker, nor names in ``keep``)."""
        folder = Path(folder)
        keep = set(keep) | {self.marker}
        removed = []
        for entry in sorted(folder.iterdir()) if folder.is_dir() else []:
            if entry.name in keep or not self.owns(entry.name):
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink(missing_ok=True)
            removed.append(entry)
        return removed

    def mark(self, folder: str | Path) -> Path:
        """Write the marker file into ``folder``."""
        path = Path(folder) / self.marker
        atomic_write_text(path, f"written by s2hgrasp {self.tool}\n")
        return path


# The tools that own their --out folders.
SAMPLE_OUTPUTS = OutputFolder(
    tool="sample.py",
    marker=".s2hgrasp-sample",
    patterns=(
        r"grasp_\d{3,}\.obj",
        r"grasps\.json",
        r"cloud\.npz",
        r"scene\.png",
        r"viewer\.html",
        r"\.s2hgrasp-sample\.tmp-\w+",  # the staging folder of a killed run
    ),
)
EVAL_OUTPUTS = OutputFolder(
    tool="eval.py",
    marker=".s2hgrasp-eval",
    patterns=(
        r"grasps\.csv",
        r"summary\.json",
        r"table\.md",
        r"per_category\.md",
        r"perception\.md",
        r"targets\.md",
        r"tradeoff\.png",
        r"renders",
        r"shards",
        r"\.(grasps|summary|table|per_category|perception|targets|tradeoff)\.\w+\.tmp\.\w+",
    ),
)
