#!/usr/bin/env bash
# Train briefly against another rsl-rl-lib major than the lock's: that rsl-rl-lib alone, installed
# into a throwaway folder that shadows the lock's copy, over the project's .venv (the lock's
# versions of everything else); its requirements are checked against them; then EaDex's
# training tests.
#
#   bash scripts/check_rsl_rl.sh            # rsl-rl-lib 5.5.2 (the lock has 6.x)
#   bash scripts/check_rsl_rl.sh 6.1.0      # any version
set -euo pipefail
cd "$(dirname "$0")/.."
VERSION="${1:-5.5.2}"
V=.venv/bin/python
[ -x "$V" ] || { echo "check_rsl_rl: no .venv (run scripts/setup.sh first)" >&2; exit 1; }
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
$V -m pip install -q --no-deps --target "$TMP/site" "rsl-rl-lib==$VERSION"
PYTHONPATH="$TMP/site" $V - "$VERSION" <<'PY'
import os
import sys
from importlib import metadata

from packaging.requirements import Requirement

want = sys.argv[1]
dist = next(d for d in metadata.distributions(path=[os.environ["PYTHONPATH"]]) if d.metadata["Name"] == "rsl-rl-lib")
bad = []
for r in map(Requirement, dist.requires or []):
    if r.marker is not None and not r.marker.evaluate({"extra": ""}):
        continue
    try:
        have = metadata.version(r.name)
    except metadata.PackageNotFoundError:
        bad.append(f"{r} (not installed)")
        continue
    if have not in r.specifier:
        bad.append(f"{r} (have {have})")
if bad:
    sys.exit(f"check_rsl_rl: rsl-rl-lib {dist.version} needs " + "; ".join(bad))
from eadex import rsl_rl_compat as c

if c.version() != want:
    sys.exit(f"check_rsl_rl: imported rsl-rl-lib {c.version()}, expected {want}")
print(f"check_rsl_rl: rsl-rl-lib {c.version()} from {dist.locate_file('')} over the lock's .venv")
PY
PYTHONPATH="$TMP/site" $V -m pytest -q -p no:cacheprovider tests/test_rsl_rl_compat.py tests/test_train.py
