"""What machine a benchmark ran on: CPU model, cores, memory, load, versions and the git commit
(the ``machine`` block of ``bench.json``)."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path

from ..usercache import cpu_model


def _version(pkg: str) -> str | None:
    try:
        from importlib.metadata import version

        return version(pkg)
    except Exception:
        return None


def _git() -> dict:
    root = Path(__file__).resolve().parents[2]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                              timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip() != ""
        return {"commit": head or None, "dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


def machine() -> dict:
    try:
        affinity = len(os.sched_getaffinity(0))
    except AttributeError:
        affinity = os.cpu_count()
    try:
        load = list(os.getloadavg())
    except OSError:
        load = None
    try:
        mem = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        mem = None
    from .. import __version__

    return {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "cpu": cpu_model(), "cores": os.cpu_count(),
            "cores_available": affinity, "memory_bytes": mem, "machine": platform.machine(),
            "system": platform.platform(), "python": platform.python_version(), "taichi": _version("taichi"),
            "numpy": _version("numpy"), "tcement": __version__, "git": _git(), "loadavg_start": load,
            "processor": platform.processor(), "cpus": os.cpu_count()}

