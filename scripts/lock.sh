#!/usr/bin/env bash
# Refresh requirements.lock: resolve pyproject.toml's ranges (extras dev, capture, sweep) afresh in a
# throwaway venv, write every resolved version, sync .venv to the new lock and run the tests.
#
#   bash scripts/lock.sh                      # newest versions within pyproject.toml's ranges
#   bash scripts/lock.sh "rsl-rl-lib<6"       # ... with extra constraints
#   EADEX_LOCK_NO_TEST=1 bash scripts/lock.sh # write the lock only
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PYTHON:-python3.11}"
[ "$("$PY" -c 'import sys; print("%d.%d" % sys.version_info[:2])')" = "3.11" ] \
  || { echo "lock: needs CPython 3.11 (PYTHON=...)" >&2; exit 1; }
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
"$PY" -m venv "$TMP/venv"
V="$TMP/venv/bin/python"
$V -m pip install -q --upgrade pip
$V -m pip install -q "torch==2.13.0"     # CPU build first (see setup.sh)
$V -m pip install -q -e ".[dev,capture,sweep,warp]" "$@"
$V -m pip check
{
  echo "# EaDex lock: every package of 'pip install -e .[dev,capture,sweep,warp]' at the version CI tests."
  echo "# CPython 3.11, Linux x86_64. Written by scripts/lock.sh on $(date -u +%Y-%m-%d); edit only through it."
  echo "# torch is the CPU build (scripts/setup.sh installs it first)."
  echo "pip==$($V -m pip --version | awk '{print $2}')"
  $V -m pip freeze --exclude-editable --all | grep -v -E '^(pip|eadex)==' | sed -E 's/^(torch==[^+]+)\+.*/\1/' | LC_ALL=C sort -f
} > requirements.lock.new
mv requirements.lock.new requirements.lock
echo "lock: wrote requirements.lock ($(grep -c '==' requirements.lock) pins)"
if [ -z "${EADEX_LOCK_NO_TEST:-}" ]; then
  bash scripts/setup.sh
  .venv/bin/python -m pytest -q -n auto tests
fi
