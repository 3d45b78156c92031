"""Compile MuJoCo Warp's kernels for the built-in scenes into Warp's kernel cache.

Warp compiles a module's kernels the first time a process launches them (on the CPU device ~90 s
for one bimanual scene, single-threaded) and caches them on disk (``~/.cache/warp``); each
xdist worker of the test suite would otherwise compile the same modules. ``.ci/run`` runs this on
one core while the other lints and type-checks. Exits 0 with a note when ``mujoco_warp`` does
not import (it is optional)."""

from __future__ import annotations

import sys
import time


def main() -> int:
    try:
        from eadex import hands, objects
        from eadex.backends import backend_class
        from eadex.scene import make_scene

        cls = backend_class("mujoco_warp")
        import warp

        warp.config.quiet = True
    except ImportError as e:
        print(f"warm_warp_kernels: skipped ({e})")
        return 0
    t0 = time.perf_counter()
    # kernels differ by geom-pair types (objects) and by DoF count and mimic joints (hands)
    scenes = [("allegro", obj) for obj in objects.names()]
    scenes += [(hand, "box") for hand in hands.names() if hand != "allegro"]
    for hand, obj in scenes:
        b = cls(make_scene(hand, obj, ("left", "right")), 2)
        b.step()
        b.close()
        print(f"warm_warp_kernels: {hand} x {obj} after {time.perf_counter() - t0:.0f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
