"""Where an export goes and how it gets there: nothing is visible under the final name until it
is complete (a temporary sibling, then a rename), and nothing is replaced without ``force``."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .errors import ExportError

#: The default output of each format inside ``RUN_DIR/export/`` (``{name}``: the run's name); vtk
#: is a folder holding the .pvd collection and one .vtp per frame.
DEFAULT_NAMES = {"usd": "{name}.usd", "vtk": "{name}_vtk", "xyz": "{name}.xyz"}  # obj: {name}_<frame>.obj


def destination(run_dir, fmt: str, name: str, out=None) -> Path:
    """The output path of ``fmt`` (``out`` if given, else ``RUN_DIR/export/<default name>``)."""
    if out is not None:
        return Path(out)
    return Path(run_dir) / "export" / DEFAULT_NAMES[fmt].format(name=name)


def check_free(dest: Path, force: bool, folder: bool) -> None:
    """Refuse an existing ``dest`` unless ``force``; refuse a file where a folder goes and back."""
    if dest.is_symlink() or dest.exists():
        if not force:
            raise ExportError(f"{dest}: exists; use --force to replace it or --out PATH for another output")
        if folder != dest.is_dir() or dest.is_symlink():
            kind = "a folder" if folder else "a file"
            raise ExportError(f"{dest}: exists and is not {kind}; give --out PATH for another output")


def temporary(dest: Path) -> Path:
    """A hidden sibling of ``dest`` that keeps its suffix (USD picks its format from the suffix)."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    return dest.with_name(f".{dest.stem}.{os.getpid()}.tmp{dest.suffix}")


def publish(tmp: Path, dest: Path) -> None:
    """Move the finished ``tmp`` (file or folder) to ``dest``, replacing what was there."""
    if tmp.is_dir():
        old = None
        if dest.exists():
            old = dest.with_name(f".{dest.name}.{os.getpid()}.old")
            os.replace(dest, old)
        os.replace(tmp, dest)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, dest)


def discard(tmp: Path) -> None:
    """Remove a half-written ``tmp``."""
    if tmp.is_dir() and not tmp.is_symlink():
        shutil.rmtree(tmp, ignore_errors=True)
    elif tmp.exists() or tmp.is_symlink():
        tmp.unlink()
