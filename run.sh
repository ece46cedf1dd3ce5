#!/usr/bin/env bash
# One entry point for a fresh machine: installs what is missing, then runs a job.
#   ./run.sh demo          the main job: grasps for the shipped example cloud (sample.py)
#   ./run.sh hand          renders of the open hand in several poses
#   ./run.sh test          the test suite (what CI runs)
#   ./run.sh python ...    any command inside the project's environment
# The environment is a virtualenv in .venv, rebuilt when pyproject.toml changes.
set -euo pipefail
cd "$(dirname "$0")"
VENV=${S2HGRASP_VENV:-.venv}

ensure_system() {
  # open3d's shared library links against libusb at import time.
  if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0'; then
    echo "[setup] installing libusb-1.0-0 (needed by open3d)" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -q libusb-1.0-0 >/dev/null 2>&1 || {
      apt-get update -q >/dev/null && apt-get install -y -q libusb-1.0-0 >/dev/null; }
  fi
}

ensure_venv() {
  local stamp="$VENV/.s2hgrasp-installed" want
  want=$(sha256sum pyproject.toml | cut -c1-16)
  if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then return; fi
  echo "[setup] creating $VENV and installing s2hgrasp (first run only)" >&2
  [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
  "$VENV/bin/python" -m pip install -q --upgrade pip >/dev/null
  # The CPU build of torch that lies on disk; installing it first keeps pip from a CUDA build.
  "$VENV/bin/python" -m pip install -q torch==2.13.0
  "$VENV/bin/python" -m pip install -q -e ".[dev]"
  echo "$want" > "$stamp"
}

ensure_system
ensure_venv
export PATH="$PWD/$VENV/bin:$PATH"
export MPLBACKEND=Agg
cmd=${1:-demo}; shift || true
case "$cmd" in
  demo) exec python scripts/sample.py --input data/examples/duck_on_table.ply \
         --out outputs/demo --overwrite "$@" ;;
  hand) exec python scripts/render_hand.py --out outputs/hand "$@" ;;
  test) exec python -m pytest -m "not slow and not gpu" "$@" ;;
  python) exec python "$@" ;;
  *) exec "$cmd" "$@" ;;
esac
