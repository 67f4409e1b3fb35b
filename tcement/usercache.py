"""What tcement measured once on this machine and keeps in the user's cache folder, so later
processes do not measure (and compile) it again: the execution choice of each scene shape.

The folder is ``$TCEMENT_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/tcement`` (default
``~/.cache/tcement``). Entries are grouped by machine (:func:`machine_key`: CPU model, core count,
OS, the tcement and taichi versions), so a cache copied to or shared with another machine, or
left by another version, is never used there. Each group is one small JSON file, written under a
temporary name and renamed (a reader sees the old file or the new one), and merged with what is
on disk at each write (two processes storing different shapes keep both). A file that cannot be
read or written is ignored: the cache only saves time, it never changes a result.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from pathlib import Path

#: Bump when the meaning of a stored entry changes (old files are then ignored).
FORMAT = 1


def cache_dir() -> Path:
    env = os.environ.get("TCEMENT_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tcement"


def taichi_cache_dir() -> str | None:
    """The folder of Taichi's offline cache for tcement's runs: ``$TCEMENT_TAICHI_CACHE_DIR``, else
    ``<cache_dir()>/taichi-<taichi version>``; None when the user chose one for Taichi itself with
    ``TI_OFFLINE_CACHE_FILE_PATH`` (Taichi applies it)."""
    if os.environ.get("TI_OFFLINE_CACHE_FILE_PATH"):
        return None
    if os.environ.get("TCEMENT_TAICHI_CACHE_DIR"):
        return os.environ["TCEMENT_TAICHI_CACHE_DIR"]
    try:
        from importlib.metadata import version

        taichi = version("taichi")
    except Exception:
        taichi = "unknown"
    return str(cache_dir() / f"taichi-{taichi}")


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo; the platform's processor string elsewhere)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_key() -> str:
    """A short hash of what makes a timing of this machine valid: CPU model, cores available,
    OS and architecture, the tcement and taichi versions."""
    from . import __version__

    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    try:
        from importlib.metadata import version

        taichi = version("taichi")
    except Exception:
        taichi = "?"
    text = "|".join([cpu_model(), str(cores), platform.system(), platform.machine(), __version__, taichi,
                     str(FORMAT)])
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _path(kind: str) -> Path:
    return cache_dir() / f"{kind}-{machine_key()}.json"


def load(kind: str) -> dict:
    """Every entry of ``kind`` stored for this machine ({} when none or unreadable)."""
    try:
        with open(_path(kind), encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def get(kind: str, key: str):
    return load(kind).get(key)


def put(kind: str, key: str, value) -> bool:
    """Store ``value`` (JSON) under ``key``; returns whether it was written."""
    path = _path(kind)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = load(kind)
        data[key] = value
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1, sort_keys=True)
        os.replace(tmp, path)
    except OSError:
        return False
    return True
