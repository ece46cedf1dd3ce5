"""Run logs: a JSONL metrics file, optional TensorBoard, and tqdm progress bars.

``metrics.jsonl`` holds one JSON object per line, each with ``kind`` ("train", "val" or
"epoch"), ``epoch`` and ``step``, plus the named numbers (loss terms, learning rate, timing).
Lines are flushed as they are written, so a killed run keeps what it logged. When a run resumes
from a checkpoint taken at step S, the lines logged after S by the killed run are dropped
(:func:`truncate_log`), so the log of a resumed run reads like that of an uninterrupted one.
Only rank 0 logs; the other ranks get a disabled logger.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO

from tqdm import tqdm

from s2hgrasp.io import atomic_write_text


class MetricsLogger:
    """Append records to ``path`` (JSON lines) and, optionally, to TensorBoard.

    enabled: False on ranks other than 0: every method is then a no-op.
    tensorboard: also write ``<run_dir>/tb`` event files when the tensorboard package is
        installed (a one-line notice otherwise; never an error).
    """

    def __init__(self, path: str | Path, *, enabled: bool = True, tensorboard: bool = False):
        self.path = Path(path)
        self.enabled = enabled
        self._fh: TextIO | None = None
        self._tb: Any = None
        if not enabled:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh = self.path.open("a")
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self._tb = SummaryWriter(log_dir=str(self.path.parent / "tb"))
            except ImportError:
                print("tensorboard is not installed; logging to JSONL only", file=sys.stderr)

    def log(self, *, kind: str, epoch: int, step: int, values: dict[str, float]) -> None:
        if not self.enabled or self._fh is None:
            return
        record: dict[str, Any] = {"kind": kind, "epoch": epoch, "step": step}
        for k, v in values.items():
            v = float(v)
            record[k] = v if math.isfinite(v) else str(v)  # JSON has no NaN / inf
        self._fh.write(json.dumps(record) + "\n")
        self._fh.flush()
        if self._tb is not None:
            for k, v in values.items():
                self._tb.add_scalar(f"{kind}/{k}", float(v), step)

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._tb is not None:
            self._tb.close()
            self._tb = None


def read_log(path: str | Path) -> list[dict[str, Any]]:
    """All records of a metrics log; a torn last line (a killed writer) is skipped."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"metrics log {path} does not exist")
    records = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def truncate_log(path: str | Path, *, step: int, epoch: int | None = None) -> None:
    """Keep only what a run had logged when its checkpoint at ``step`` / ``epoch`` was taken.

    Drops the records with a later step and, when ``epoch`` (epochs completed) is given, the
    "epoch" and "val" records of later epochs: a checkpoint taken at the last step of an epoch
    (``ckpt_every_steps``) comes before that epoch's end-of-epoch records, which the resumed
    run writes again. Rewritten atomically; no file is fine.
    """
    path = Path(path)
    if not path.is_file():
        return

    def keep(r: dict[str, Any]) -> bool:
        if int(r.get("step", 0)) > step:
            return False
        late = epoch is not None and int(r.get("epoch", 0)) > epoch
        return not (late and r.get("kind") in ("epoch", "val"))

    kept = [r for r in read_log(path) if keep(r)]
    atomic_write_text(path, "".join(json.dumps(r) + "\n" for r in kept))


def progress_bar(iterable: Iterable[Any], *, total: int, desc: str, enabled: bool) -> tqdm:  # type: ignore[type-arg]
    """A tqdm bar over ``iterable`` (disabled on non-main ranks or when asked)."""
    return tqdm(
        iterable, total=total, desc=desc, disable=not enabled, dynamic_ncols=True, leave=False
    )


def format_terms(values: dict[str, float]) -> dict[str, str]:
    """Short strings for a progress-bar postfix: ``{"total": "1.23e-02", ...}``."""
    return {k: f"{v:.3g}" for k, v in values.items()}
