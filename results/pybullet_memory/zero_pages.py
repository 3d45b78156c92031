# benchmarks/README.md, PyBullet memory: what releasing a client's all-zero pages would save.
# Run from the repo root: python results/pybullet_memory/zero_pages.py   (forks one child per mode)
# A DIRECT client zero-fills two 8.5 MB command buffers at connect and then uses their first pages.
# madvise(MADV_DONTNEED) of an all-zero private anonymous page is invisible to the process (the next
# access sees a zero-filled page) unless it is written between the check and the madvise. This
# prototype therefore only runs single-threaded (OpenBLAS pinned to 1 thread) and only touches
# glibc mmapped chunks (16-byte header, IS_MMAPPED) that appeared during the client's build: memory
# owned by one live C++ allocation, which nothing writes while Python runs. Not adopted (README).
import os
import subprocess
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
import ctypes  # noqa: E402
import hashlib  # noqa: E402

import numpy as np  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")


def regions():
    out = []
    with open("/proc/self/maps") as f:
        for line in f:
            parts = line.split()
            if parts[1] == "rw-p" and len(parts) == 5:  # private anonymous, not [heap] / [stack]
                out.append(tuple(int(x, 16) for x in parts[0].split("-")))
    return out


def new_ranges(before, after):
    res = []
    for a, b in after:
        cur = a
        for oa, ob in sorted(before):
            if ob <= cur or oa >= b:
                continue
            if oa > cur:
                res.append((cur, oa))
            cur = max(cur, ob)
        if cur < b:
            res.append((cur, b))
    return res


def chunks(s, e):
    out, a = [], s
    while a + 16 <= e:
        prev, size = (ctypes.c_uint64 * 2).from_address(a)
        n = size & ~0x7
        if prev != 0 or not size & 0x2 or n % PAGE or n == 0 or a + n > e:
            break
        out.append((a, a + n))
        a += n
    return out


def release(ranges, madvise):
    freed = 0
    for s, e in ranges:
        for a, b in chunks(s, e):
            a += PAGE  # the chunk header's page is never all zero
            n = (b - a) // PAGE
            if n <= 0:
                continue
            pages = np.ctypeslib.as_array((ctypes.c_uint64 * (n * PAGE // 8)).from_address(a)).reshape(n, PAGE // 8)
            zero = np.flatnonzero(~pages.any(axis=1))
            if len(zero):
                cut = np.flatnonzero(np.diff(zero) != 1)
                for x, y in zip(np.r_[zero[0], zero[cut + 1]].tolist(), (np.r_[zero[cut], zero[-1]] + 1).tolist()):
                    if madvise(a + x * PAGE, (y - x) * PAGE, 4) == 0:  # MADV_DONTNEED
                        freed += (y - x) * PAGE
    return freed


def rss_mb():
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith("VmRSS")) / 1024


def child(mode, n):
    import pybullet as p

    from eadex import scene
    from eadex.backends import _pybullet_build as B

    libc = ctypes.CDLL(None, use_errno=True)
    madvise = libc.madvise
    madvise.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
    spec = scene.make_scene("allegro", "box")
    threads = len(os.listdir("/proc/self/task"))
    assert threads == 1, f"{threads} threads: the release is only safe single-threaded"
    r0, freed, clients = rss_mb(), 0, []
    for _ in range(n):
        before = regions()
        c, bodies, hands = B.build_client(spec)
        if mode == "release":
            freed += release(new_ranges(before, regions()), madvise)
        clients.append((c, bodies, hands))
    grow = (rss_mb() - r0) / n
    h = hashlib.sha256()  # physics of every client, 200 steps from the build: same in both modes?
    for c, bodies, hands in clients:
        for _ in range(200):
            p.stepSimulation(physicsClientId=c)
        for b in [bodies["object"], *hands]:
            pos, quat = p.getBasePositionAndOrientation(b, physicsClientId=c)
            h.update(np.array(pos + quat).tobytes())
            for j in range(p.getNumJoints(b, physicsClientId=c)):
                h.update(np.array(p.getJointState(b, j, physicsClientId=c)[:2]).tobytes())
    print(f"{mode:8s} {n} scene clients: RSS growth {grow:.1f} MB per client, base {r0:.0f} MB, "
          f"released {freed / n / 2**20:.1f} MB per client (mapped pages), physics sha256 {h.hexdigest()[:16]}")


if __name__ == "__main__":
    if len(sys.argv) == 3:
        child(sys.argv[1], int(sys.argv[2]))
    else:
        for mode in ("keep", "release"):
            subprocess.run([sys.executable, __file__, mode, "32"], check=True)
