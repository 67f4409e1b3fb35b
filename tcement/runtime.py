"""Taichi runtime set-up: one ``ti.init`` per (arch, threads), shared by every model.

Re-initialising Taichi destroys every field, so a change of arch or thread count invalidates
simulations built before it; :func:`generation` lets them notice.

Taichi's offline cache (its compiled kernels on disk) lives in tcement's own cache folder
(:func:`offline_cache_dir`) with room for 1 GiB, unless ``TI_OFFLINE_CACHE_FILE_PATH`` names
another; a stale lock on it is removed first (:func:`clear_stale_cache_lock`).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time

import taichi as ti

_ARCHS = {"cpu": "cpu", "vulkan": "vulkan", "cuda": "cuda", "gpu": "gpu"}
_current: tuple | None = None
_generation = 0


#: Taichi's offline cache (compiled kernels on disk) is guarded by a lock file that a process
#: holds for well under a second while it reads or writes the cache index. A lock older than this
#: (s) was left by a process killed in between, and makes every later process on the machine
#: compile all its kernels again (Taichi cannot read the cache and says so on each start).
STALE_CACHE_LOCK_S = 60.0


#: Size (bytes) the offline cache may reach before Taichi evicts its least recently used quarter.
#: Taichi's default, 100 MiB in a folder every Taichi program shares, is reached in a few test
#: runs here (every new scene adds kernels of ~20 kB each), and then the step kernels of the
#: shipped scenes are evicted and compiled again (seconds each).
OFFLINE_CACHE_BYTES = 1 << 30


def offline_cache_dir() -> str | None:
    """tcement's own folder for Taichi's offline cache (see :func:`tcement.usercache.taichi_cache_dir`)."""
    from .usercache import taichi_cache_dir

    return taichi_cache_dir()


def clear_stale_cache_lock(cache_dir: str | None = None) -> bool:
    """Remove the lock of Taichi's offline cache in ``cache_dir`` (default: Taichi's own) when
    it is older than STALE_CACHE_LOCK_S. Returns whether one was removed."""
    if cache_dir is None:
        from taichi.lang import impl

        cache_dir = impl.default_cfg().offline_cache_file_path
    lock = os.path.join(cache_dir, "ticache.lock")
    try:
        if time.time() - os.stat(lock).st_mtime <= STALE_CACHE_LOCK_S:
            return False
        os.unlink(lock)
    except OSError:  # no lock (the usual case), or another process removed it first
        return False
    return True


def generation() -> int:
    return _generation


def current() -> tuple | None:
    return _current


def ensure(arch: str = "cpu", threads: int | None = None, debug: bool = False) -> int:
    """Initialise Taichi for ``arch`` ("cpu", "vulkan", "cuda") unless already so. Returns the
    runtime generation number."""
    global _current, _generation
    if arch not in _ARCHS:
        raise ValueError(f"arch must be one of {sorted(_ARCHS)}, got {arch!r}")
    if threads is not None and (int(threads) != threads or threads < 1):
        raise ValueError(f"threads must be a positive integer, got {threads!r}")
    want = (arch, None if threads is None else int(threads), bool(debug))
    if _current == want:
        return _generation
    kwargs = dict(arch=getattr(ti, _ARCHS[arch]), log_level=ti.WARN, debug=debug,
                  offline_cache=True, random_seed=0)
    if threads is not None:
        kwargs["cpu_max_num_threads"] = int(threads)
    # Taichi's advanced IR optimisations cost 5-10x compile time on our fused, unrolled step
    # kernels and measured no faster here (bench core, 2 threads); opt back in with
    # TCEMENT_TI_ADVANCED_OPT=1.
    kwargs["advanced_optimization"] = os.environ.get("TCEMENT_TI_ADVANCED_OPT", "") == "1"
    cache = offline_cache_dir()
    if cache is not None:
        kwargs["offline_cache_file_path"] = cache
        if not os.environ.get("TI_OFFLINE_CACHE_MAX_SIZE_OF_FILES"):
            kwargs["offline_cache_max_size_of_files"] = OFFLINE_CACHE_BYTES
    clear_stale_cache_lock(cache)
    from . import taichi_frontend

    taichi_frontend.install()
    with contextlib.redirect_stdout(sys.stderr):  # its "Starting on arch" line; stdout is the caller's
        ti.init(**kwargs)
    got = ti.lang.impl.current_cfg().arch
    if arch != "gpu" and got != getattr(ti, _ARCHS[arch]):
        ti.reset()
        _current = None
        raise RuntimeError(f"Taichi could not start on arch {arch!r} (fell back to {got}); "
                           "use arch='cpu' or install the backend's drivers")
    _current = want
    _generation += 1
    return _generation
