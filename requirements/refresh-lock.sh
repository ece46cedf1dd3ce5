#!/usr/bin/env bash
# Rewrites requirements/lock.txt: resolves pyproject.toml (with the dev extra) into a fresh
# virtualenv and freezes it. Run from anywhere; then run ./.ci/run and commit the new lock.
set -euo pipefail
cd "$(dirname "$0")/.."
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m venv "$tmp/venv"
py="$tmp/venv/bin/python"
"$py" -m pip install -q --upgrade pip >/dev/null
# torch first, alone: the pin picks the CPU wheel where one lies on disk (a CUDA build otherwise).
"$py" -m pip install -q torch==2.13.0
"$py" -m pip install -q -e ".[dev]"
{
  echo "# Exact versions that ./run.sh and .ci/run install (pip install -r requirements/lock.txt,"
  echo "# then pip install --no-deps -e .). Made by requirements/refresh-lock.sh: a fresh venv,"
  echo "# torch==2.13.0 first, then pip install -e \".[dev]\", then pip freeze --exclude-editable"
  echo "# (local version labels such as +cpu dropped, so every line is name==version)."
  echo "# Python $("$py" -c 'import platform; print(platform.python_version())'), $(date -u +%Y-%m-%d)."
  echo "# Refresh: requirements/refresh-lock.sh && ./.ci/run"
  "$py" -m pip freeze --exclude-editable | sed -E 's/^([^=]+==[^+]+)\+.*$/\1/'
} > requirements/lock.txt.tmp
mv requirements/lock.txt.tmp requirements/lock.txt
echo "wrote requirements/lock.txt ($(grep -c '^[^#]' requirements/lock.txt) pins)"
