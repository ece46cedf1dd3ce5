"""The command-line conventions shared by every script in ``scripts/`` (standard library only).

A script's ``main(argv)`` is wrapped by :func:`main_wrapper`: the project's expected errors
(``ValueError`` — which covers ``ConfigError`` and ``InputError`` — and ``OSError``) become one
line ``"<script>: error: <reason>"`` on stderr and exit status 2; Ctrl-C gives status 130.
Scripts check their arguments (:func:`check_input_file`, :func:`check_writable_dir`,
:func:`check_config_file`) before they import torch, open3d or trimesh, so a typo costs a
fraction of a second, not the seconds those imports take. Nothing here may import a heavy
package: ``tests/misc/test_cli_imports.py`` checks that a failed call never loads torch.
"""

from __future__ import annotations

import errno
import functools
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import NoReturn

__all__ = [
    "CLIError",
    "check_config_file",
    "check_eval_csv",
    "check_eval_dataset",
    "check_input_file",
    "check_writable_dir",
    "error_line",
    "fail",
    "main_wrapper",
]

# What a script reports as bad input (one line, status 2) rather than as a traceback.
EXPECTED_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError)


class CLIError(ValueError):
    """Bad command-line input, found by a script's own checks."""


def fail(msg: str) -> NoReturn:
    """Stop the script with ``msg`` as its one-line error (status 2)."""
    raise CLIError(msg)


def error_line(exc: BaseException) -> str:
    """One line for ``exc``: its first non-empty line, whitespace collapsed."""
    for line in str(exc).splitlines():
        if line.strip():
            return " ".join(line.split())
    return type(exc).__name__


def main_wrapper(
    prog: str, *, extra: tuple[type[BaseException], ...] = ()
) -> Callable[[Callable[[list[str] | None], int]], Callable[[list[str] | None], int]]:
    """Decorate a script's ``main(argv) -> status`` with the project's error convention.

    prog: the script's name in messages (``"sample.py"``). extra: more exception types the
    script reports as one-line errors (``FloatingPointError`` for a diverged training).
    """
    caught = EXPECTED_ERRORS + tuple(extra)

    def decorate(main: Callable[[list[str] | None], int]) -> Callable[[list[str] | None], int]:
        @functools.wraps(main)
        def wrapped(argv: list[str] | None = None) -> int:
            try:
                return main(argv)
            except caught as exc:
                print(f"{prog}: error: {error_line(exc)}", file=sys.stderr)
                return 2
            except KeyboardInterrupt:
                print(f"{prog}: interrupted", file=sys.stderr)
                return 130

        return wrapped

    return decorate


def check_input_file(path: str | Path, *, what: str = "input") -> Path:
    """``path`` as a Path, or a :class:`CLIError` when it is not a readable file."""
    p = Path(path)
    if not p.exists():
        fail(f"{what} {p} does not exist")
    if not p.is_file():
        fail(f"{what} {p} is not a file")
    if not os.access(p, os.R_OK):
        fail(f"{what} {p} is not readable")
    return p


def check_eval_csv(path: str | Path) -> Path:
    """The per-grasp ``grasps.csv`` that ``path`` names: an ``eval.py`` output folder (its
    ``grasps.csv``) or the CSV itself; a :class:`CLIError` when it is not a readable file."""
    p = Path(path)
    return check_input_file(p / "grasps.csv" if p.is_dir() else p, what="grasps.csv")


def check_eval_dataset(root: str | Path) -> dict:
    """The scene-set description (``meta.scenes``) of the ``eval.py`` output folder ``root``,
    or a :class:`CLIError` when its ``summary.json`` is missing, is not an evaluation summary,
    or was not made on a dataset split (the diagnosis scripts read the dataset's meshes)."""
    root = Path(root)
    summary = check_input_file(root / "summary.json", what="summary.json")
    try:
        scenes = json.loads(summary.read_text())["meta"]["scenes"]
        kind = scenes.get("kind")
    except (ValueError, KeyError, TypeError, AttributeError):
        fail(f"{root}/summary.json is not an eval.py summary")
    if kind != "dataset":
        fail(f"{root}: not an evaluation of a dataset split (scenes: {kind!r})")
    return scenes


def check_writable_dir(path: str | Path, *, what: str = "--out") -> Path:
    """Check that files can be written into the folder ``path`` (which may not exist yet).

    An existing folder gets a test file written and removed inside it; a missing one, in its
    nearest existing ancestor (the one ``mkdir -p`` would create it in). Nothing is created, so
    a run that fails later leaves no empty folder behind. Returns ``path`` as given.
    """
    p = Path(path)
    probe = p
    while not probe.exists():
        if probe.is_symlink():  # a dangling link: mkdir would fail on it
            fail(f"{what} {p}: {probe} is a broken link")
        parent = probe.parent
        if parent == probe:
            break
        probe = parent
    if not probe.is_dir():
        fail(f"{what} {p}: {probe} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=probe, prefix=".s2hgrasp-write-test-"):
            pass
    except OSError as exc:
        # /proc and the like refuse new files with ENOENT, which reads oddly: say it plainly.
        missing = exc.errno == errno.ENOENT
        reason = "no new files allowed" if missing else exc.strerror or type(exc).__name__
        fail(f"{what} {p}: cannot write in {probe} ({reason})")
    return p


def check_config_file(path: str | Path, *, what: str = "--config") -> Path:
    """Check that a YAML config file exists and parses (its ``_base_`` chain included).

    Only the YAML is checked here (cheaply, before heavy imports); the keys are checked
    against the config dataclass when the script builds it.
    """
    p = check_input_file(path, what=what)
    from s2hgrasp.config.core import read_config_file  # yaml only

    read_config_file(p)
    return p
