"""run.sh: which environment it runs, for absolute, relative and default S2HGRASP_VENV.

Each case runs the real run.sh from a copy of the repository's install files, against a fake
virtualenv (pyvenv.cfg + a bin/python link to this interpreter's base) whose install stamp already
matches, so nothing is installed; ``sys.prefix`` then tells which environment actually ran.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
LOCK = Path("requirements/lock.txt")
BASE_PYTHON = Path(os.path.realpath(sys._base_executable))

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _stamp(repo: Path) -> str:
    """What run.sh writes after an install: sha256 of pyproject.toml then the lock, 16 hex."""
    data = (repo / "pyproject.toml").read_bytes() + (repo / LOCK).read_bytes()
    return hashlib.sha256(data).hexdigest()[:16]


def _mini_repo(root: Path) -> Path:
    repo = root / "repo"
    (repo / LOCK.parent).mkdir(parents=True)
    for name in ("run.sh", "pyproject.toml", str(LOCK)):
        shutil.copy2(REPO / name, repo / name)
    return repo


def _fake_venv(path: Path, stamp: str) -> Path:
    (path / "bin").mkdir(parents=True)
    (path / "pyvenv.cfg").write_text(
        f"home = {BASE_PYTHON.parent}\ninclude-system-site-packages = false\n"
    )
    (path / "bin" / "python").symlink_to(BASE_PYTHON)
    (path / ".s2hgrasp-installed").write_text(stamp + "\n")
    return path


def _run(repo: Path, args: list[str], *, cwd: Path, venv: str | None):
    env = {k: v for k, v in os.environ.items() if k != "S2HGRASP_VENV"}
    if venv is not None:
        env["S2HGRASP_VENV"] = venv
    # Should run.sh ever try to install here, pip finds nothing instead of downloading.
    env.update(PIP_NO_INDEX="1", PIP_CONFIG_FILE=os.devnull, PIP_FIND_LINKS="")
    return subprocess.run(
        ["bash", str(repo / "run.sh"), *args],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )


PREFIX = ["python", "-c", "import sys; print(sys.prefix)"]


@pytest.mark.parametrize("kind", ["absolute", "relative", "relative-dotdot", "with space"])
def test_runs_the_named_environment(tmp_path: Path, kind: str) -> None:
    repo = _mini_repo(tmp_path)
    caller = tmp_path / "caller"
    caller.mkdir()
    if kind == "absolute":
        venv = _fake_venv(tmp_path / "envs" / "abs", _stamp(repo))
        arg = str(venv)
    elif kind == "relative":  # relative to the caller's directory, not to the repository
        venv = _fake_venv(caller / "envs" / "rel", _stamp(repo))
        arg = "envs/rel"
    elif kind == "relative-dotdot":
        venv = _fake_venv(tmp_path / "up", _stamp(repo))
        arg = "../up"
    else:
        venv = _fake_venv(tmp_path / "my envs" / "v", _stamp(repo))
        arg = str(venv)
    out = _run(repo, PREFIX, cwd=caller, venv=arg)
    assert out.returncode == 0, out.stderr
    assert "[setup]" not in out.stderr  # nothing installed, libusb included
    assert Path(out.stdout.strip()).resolve() == venv.resolve()


def test_default_is_dot_venv_next_to_run_sh(tmp_path: Path) -> None:
    repo = _mini_repo(tmp_path)
    venv = _fake_venv(repo / ".venv", _stamp(repo))
    out = _run(repo, PREFIX, cwd=tmp_path, venv=None)
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()).resolve() == venv.resolve()


def test_other_commands_find_the_environment_first_on_path(tmp_path: Path) -> None:
    repo = _mini_repo(tmp_path)
    venv = _fake_venv(tmp_path / "abs", _stamp(repo))
    out = _run(repo, ["sh", "-c", "command -v python"], cwd=tmp_path, venv=str(venv))
    assert out.returncode == 0, out.stderr
    assert Path(out.stdout.strip()) == venv / "bin" / "python"


def test_a_changed_lock_triggers_a_reinstall(tmp_path: Path) -> None:
    # The fake environment has no pip, so the reinstall that must start fails at once.
    repo = _mini_repo(tmp_path)
    venv = _fake_venv(tmp_path / "abs", _stamp(repo))
    with open(repo / LOCK, "a") as f:
        f.write("# changed\n")
    out = _run(repo, PREFIX, cwd=tmp_path, venv=str(venv))
    assert "[setup] installing" in out.stderr
    assert out.returncode != 0
    assert out.stdout.strip() == ""
