"""``eadex info``: versions of every dependency, the lock's status, backends, hands, objects, paths."""

from __future__ import annotations

import argparse
import json
import os
import re
from importlib import metadata
from pathlib import Path
from typing import Any

#: the lock file ``scripts/setup.sh`` installs from (at the root of a source checkout)
LOCK_NAME = "requirements.lock"
_REQ_NAME = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)")


def _canon(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _installed(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def dependency_versions() -> dict[str, str | None]:
    """Installed version of every distribution EaDex declares (all extras included), by
    distribution name, from the package metadata (None: not installed)."""
    try:
        reqs = metadata.requires("eadex") or []
    except metadata.PackageNotFoundError:
        reqs = []
    names: list[str] = []
    for r in reqs:
        m = _REQ_NAME.match(r)
        if m and _canon(m.group(1)) not in {_canon(n) for n in names}:
            names.append(m.group(1))
    return {n: _installed(n) for n in names}


def find_lock() -> Path | None:
    """``requirements.lock`` of the checkout this package was installed from, if any."""
    cand = Path(__file__).resolve().parents[2] / LOCK_NAME
    return cand if cand.is_file() else None


def parse_lock(path: Path) -> dict[str, str]:
    """``{canonical name: version}`` of a lock file's ``name==version`` lines (error names the line)."""
    pins: dict[str, str] = {}
    for i, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "==" not in line:
            raise ValueError(f"{path}:{i}: expected 'name==version', got {line!r}")
        name, ver = line.split("==", 1)
        pins[_canon(name.split("[", 1)[0])] = ver.strip()
    return pins


def _same(installed: str, locked: str) -> bool:
    # the lock pins torch without its local label (2.13.0 matches the installed 2.13.0+cpu)
    return installed == locked or installed.split("+", 1)[0] == locked


def lock_status() -> dict[str, Any]:
    """Whether the installed distributions are exactly the lock's: ``status`` is ``"matches"``,
    ``"differs"`` (see ``differences``: name -> [installed, locked]) or ``"no lock"``."""
    path = find_lock()
    if path is None:
        return {"status": "no lock", "path": None, "pins": 0, "differences": {}}
    pins = parse_lock(path)
    diff: dict[str, list[str | None]] = {}
    for name, ver in pins.items():
        have = _installed(name)
        if have is None or not _same(have, ver):
            diff[name] = [have, ver]
    return {
        "status": "matches" if not diff else "differs",
        "path": str(path),
        "pins": len(pins),
        "differences": diff,
    }


def _lock_line(lock: dict[str, Any]) -> str:
    if lock["status"] == "no lock":
        return "no lock file (not installed from a checkout)"
    if lock["status"] == "matches":
        return f"installed = lock ({lock['pins']} pins, {lock['path']})"
    items = ", ".join(f"{k} {v[0] or 'missing'} (lock {v[1]})" for k, v in sorted(lock["differences"].items()))
    return f"{len(lock['differences'])} of {lock['pins']} differ from {lock['path']}: {items}"


def _aot_packages(folder: Path) -> dict[str, Any]:
    """The ahead-of-time step packages kept in ``folder`` (eadex.step_aot): count and MB."""
    from eadex.paths import AOT_STEP_GLOB

    sizes = [p.stat().st_size for p in folder.glob(AOT_STEP_GLOB)] if folder.is_dir() else []
    return {"folder": str(folder), "packages": len(sizes), "mb": round(sum(sizes) / 2**20, 1)}


def _mujoco_native() -> str:
    """Where the MuJoCo backend's C reads were loaded from, or why it runs its numpy path."""
    try:
        from eadex.backends import _mj_native
    except ImportError as e:  # mujoco not installed
        return f"numpy ({e})"
    return _mj_native.describe()


def collect() -> dict[str, Any]:
    """Everything ``eadex info`` prints, as a dict."""
    import eadex
    from eadex import backends, hands, objects, paths
    from eadex.demo.detect import MODEL_ENV

    return {
        "eadex": eadex.__version__,
        "versions": dependency_versions(),
        "lock": lock_status(),
        "backends": {"known": list(backends.names()), "available": list(backends.available())},
        "hands": list(hands.names()),
        "objects": list(objects.names()),
        "assets": str(paths.assets_dir()),
        "cache": str(paths.cache_dir()),
        "aot_step": _aot_packages(paths.aot_step_dir()),
        "mujoco_native": _mujoco_native(),
        "hand_model": os.environ.get(MODEL_ENV) or str(paths.cache_dir() / "models" / "hand_landmarker.task"),
        "shared": str(paths.shared_dir()) if paths.shared_dir() else None,
    }


def _run(args: argparse.Namespace) -> int:
    if args.lock_status:
        lock = lock_status()
        print(_lock_line(lock))
        return 0 if lock["status"] != "differs" else 1
    info = collect()
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"EaDex {info['eadex']}")
    for k, v in info["versions"].items():
        print(f"  {k:16s} {v or 'not installed'}")
    print(f"lock:       {_lock_line(info['lock'])}")
    print(f"backends:   {', '.join(info['backends']['available'])} (known: {', '.join(info['backends']['known'])})")
    print(f"hands:      {', '.join(info['hands'])}")
    print(f"objects:    {', '.join(info['objects'])}")
    print(f"assets:     {info['assets']}")
    print(f"cache:      {info['cache']}")
    aot = info["aot_step"]
    print(f"aot step:   {aot['packages']} packages, {aot['mb']} MB in {aot['folder']} (compile_step='aot')")
    print(f"mujoco C:   {info['mujoco_native']}")
    print(f"hand model: {info['hand_model']}")
    print(f"shared:     {info['shared']}")
    return 0


def register(sub: Any) -> None:
    """Add ``info``."""
    p = sub.add_parser("info", help="versions, lock status, backends, hands, objects, paths")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument(
        "--lock-status",
        action="store_true",
        help="only compare the installed versions with the lock (exit 1 if they differ)",
    )
    p.set_defaults(func=_run)
