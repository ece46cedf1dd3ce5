"""requirements/lock.txt agrees with pyproject.toml: one exact pin per dependency, in range."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

REPO = Path(__file__).resolve().parents[2]
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([0-9][0-9A-Za-z.!_-]*)$")


def _declared() -> list[str]:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    extras = project.get("optional-dependencies", {})
    return list(project["dependencies"]) + [r for group in extras.values() for r in group]


def _problems(declared: list[str], lock_text: str) -> list[str]:
    """Every way the lock fails the declared requirements; [] when it agrees."""
    problems, pins = [], {}
    for number, raw in enumerate(lock_text.splitlines(), 1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        m = PIN.match(line)
        if m is None:
            problems.append(f"line {number} is not name==version: {raw!r}")
            continue
        pins.setdefault(canonicalize_name(m[1]), []).append(m[2])
    for name, versions in pins.items():
        if len(versions) > 1:
            problems.append(f"{name} pinned {len(versions)} times")
    for text in declared:
        req = Requirement(text)
        versions = pins.get(canonicalize_name(req.name), [])
        if not versions:
            problems.append(f"{req.name} is not in the lock")
        elif not req.specifier.contains(Version(versions[0]), prereleases=True):
            problems.append(f"{req.name}=={versions[0]} is outside {req.specifier}")
    return problems


def test_lock_pins_every_dependency_inside_its_range() -> None:
    lock = (REPO / "requirements" / "lock.txt").read_text()
    assert _problems(_declared(), lock) == []


def test_lock_does_not_pin_the_project_itself() -> None:
    lock = (REPO / "requirements" / "lock.txt").read_text()
    assert not re.search(r"^s2hgrasp\b", lock, flags=re.M | re.I)


def test_checker_reports_each_kind_of_disagreement() -> None:
    lock = "# header\nnumpy==2.4.6\nNumPy==2.4.6\ntrimesh==6.0.0\ntorch==2.13.0+cpu\n-e .\n"
    problems = _problems(["numpy>=1.26,<3", "trimesh>=4,<6", "scipy>=1.11"], lock)
    assert problems == [
        "line 5 is not name==version: 'torch==2.13.0+cpu'",
        "line 6 is not name==version: '-e .'",
        "numpy pinned 2 times",
        "trimesh==6.0.0 is outside <6,>=4",
        "scipy is not in the lock",
    ]
    assert _problems(["numpy>=1.26,<3"], "numpy==2.4.6\n") == []
