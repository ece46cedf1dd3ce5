#!/usr/bin/env bash
# One entry point for a fresh machine: installs what is missing, then runs a job.
#   ./run.sh demo          the main job: grasps for the shipped example cloud (sample.py)
#   ./run.sh hand          renders of the open hand in several poses
#   ./run.sh test          the test suite (what CI runs)
#   ./run.sh python ...    any command inside the project's environment
#   ./run.sh CMD ...       any other command, with the environment's bin/ first on PATH
# The environment is a virtualenv in .venv (or $S2HGRASP_VENV: an absolute path, or one relative
# to the directory you call from), installed from the exact versions in requirements/lock.txt and
# reinstalled when pyproject.toml or the lock changes.
set -euo pipefail
ROOT=$(CDPATH= cd -- "$(dirname -- "$0")" && pwd)
VENV=${S2HGRASP_VENV:-$ROOT/.venv}
# Resolve once, against the caller's directory, before the cd below.
case "$VENV" in /*) ;; *) VENV="$PWD/$VENV" ;; esac
cd "$ROOT"
LOCK=requirements/lock.txt
PY="$VENV/bin/python"

ensure_system() {
  # open3d's shared library links against libusb at import time. (grep reads all of ldconfig's
  # output: with -q it could exit first, and pipefail would then report ldconfig's SIGPIPE.)
  if ! ldconfig -p 2>/dev/null | grep -F 'libusb-1.0.so.0' >/dev/null; then
    echo "[setup] installing libusb-1.0-0 (needed by open3d)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || {
      apt-get update -q >/dev/null && apt-get install -y -q libusb-1.0-0 >/dev/null; }
  fi
}

ensure_venv() {
  local stamp="$VENV/.s2hgrasp-installed" want
  # Keep in step with tests/misc/test_install_runsh.py.
  want=$(cat pyproject.toml "$LOCK" | sha256sum | cut -c1-16)
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then return; fi
  echo "[setup] installing s2hgrasp into $VENV from $LOCK (first run only)" >&2
  [ -x "$PY" ] || python3 -m venv "$VENV"
  "$PY" -m pip install -q --upgrade pip >/dev/null
  # The lock pins torch==2.13.0: the CPU wheel where one lies on disk (pip's find-links), else
  # PyPI's build of that version.
  "$PY" -m pip install -q -r "$LOCK"
  "$PY" -m pip install -q --no-deps -e .
  local broken
  if ! broken=$("$PY" -m pip check 2>&1); then
    echo "[setup] $LOCK does not satisfy pyproject.toml: $broken" >&2; exit 1
  fi
  echo "$want" > "$stamp"
}

ensure_system
ensure_venv
export PATH="$VENV/bin:$PATH"
export MPLBACKEND=Agg
cmd=${1:-demo}; shift || true
case "$cmd" in
  demo) exec "$PY" scripts/sample.py --input data/examples/duck_on_table.ply \
         --out outputs/demo --overwrite "$@" ;;
  hand) exec "$PY" scripts/render_hand.py --out outputs/hand "$@" ;;
  test) exec "$PY" -m pytest -m "not slow and not gpu" "$@" ;;
  python) exec "$PY" "$@" ;;
  *) exec "$cmd" "$@" ;;
esac
