"""One cell on a worker: parse its resolved config, call :func:`tcement.run.run` in a scratch
folder, and send back the outputs (file bytes) with one result row.

The worker never writes into the sweep's folder: the client does, once a cell has come back, so
a killed worker or a lost connection leaves no half-written cell, and workers on other machines
need no shared disk. A cell that raises (a blow-up, an unstable dt, any error) or runs past its
time limit still returns: its row says ``failed`` or ``timeout`` with a one-line error, and the
outputs written until then come back too.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

__all__ = ["run_cell", "outcome_class", "CellTimeout", "SUMMARY_COLUMNS", "METRICS", "OUTCOMES", "SHATTERS"]

#: The sweep table's columns copied from each cell's summary.json (keys of the summary, not the
#: per-frame measures of metrics.csv).
SUMMARY_COLUMNS = ("fragments_final", "fragments_max", "fragments_after_impact", "broken_links", "t_first_break",
                   "t_impact", "t_collapse", "max_damage_final", "steps")
METRICS = SUMMARY_COLUMNS  # its old name


class CellTimeout(Exception):
    """The cell ran past ``--cell-timeout``."""


#: Outcome class of a final fragment count (the paper's three outcomes, and two between them).
OUTCOMES = {0: "none", 1: "resists", 2: "breaks_in_two", 3: "breaks_in_three"}
SHATTERS = "shatters"


def outcome_class(fragments) -> str | None:
    """The outcome by final fragment count: resists (1 fragment), breaks_in_two (2),
    breaks_in_three (3), shatters (more than 3); None when unknown."""
    if fragments is None:
        return None
    n = int(fragments)
    return SHATTERS if n > 3 else OUTCOMES[n]


def _raise_in(thread_id: int, exc_type) -> None:
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread_id), ctypes.py_object(exc_type))


def _one_line(e: BaseException) -> str:
    return " ".join(f"{type(e).__name__}: {e}".split())[:500]


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except Exception:  # called outside a worker (tests, the serial path)
        return f"{socket.gethostname()}:{os.getpid()}"


def _still_from_video(out: Path) -> None:
    """With video on (and so no --frame still), keep the video's last frame as still_<t>.png."""
    import json

    vids = sorted(out.glob("*.mp4"))
    if not vids:
        return
    try:
        import imageio.v3 as iio

        last = None
        for frame in iio.imiter(vids[0]):
            last = frame
        if last is None:
            return
        from ..video import write_png

        t = json.loads((out / "summary.json").read_text())["duration"]
        write_png(out / f"still_{t:.3f}.png", last)
    except Exception:
        pass


_SCRATCH = "tcement-cell-"


def _clean_stale_scratch() -> None:
    """Remove the scratch folders of cells whose worker process is gone (killed mid-cell)."""
    for p in Path(tempfile.gettempdir()).glob(f"{_SCRATCH}*-*-*"):
        pid = p.name[len(_SCRATCH):].split("-", 1)[0]
        if not pid.isdigit() or not 0 < int(pid) < 2**22 or int(pid) == os.getpid():
            continue
        if _gone(int(pid)):
            shutil.rmtree(p, ignore_errors=True)


def _gone(pid: int) -> bool:
    """Whether process ``pid`` has ended: no such process, or one that is dead but not yet
    reaped by its parent (a zombie: a killed worker whose nanny has not waited for it yet, while
    the scheduler already gave its cell to another worker)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except (OSError, OverflowError):  # alive (another user's), or not a pid
        return False
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False  # no /proc (not Linux): alive as far as we can tell
    state = stat.rsplit(")", 1)[-1].split()[:1]  # the field after the command name, which may hold spaces
    return bool(state) and state[0] in ("Z", "X")


def run_cell(cell: dict, timeout: float | None = None) -> dict:
    """Run one cell (``{"id", "config", "source", "outputs"}``; see engine.py) and return
    ``{"row": {...}, "files": {relative path: bytes}}``. Never raises for a problem of the
    cell itself."""
    import json

    import yaml

    from ..config import parse_config
    from ..run import run

    t0 = time.perf_counter()
    row = {"status": "failed", "error": None, "worker": _worker_name()}
    _clean_stale_scratch()
    scratch = Path(tempfile.mkdtemp(prefix=f"{_SCRATCH}{os.getpid()}-{cell['id']}-"))
    out = scratch / "cell"
    timer = None
    state = {"fired": False, "done": False}
    lock = threading.Lock()
    try:
        cfg = parse_config(yaml.safe_load(cell["config"]), source=cell.get("source") or "<sweep cell>")
        outs = cell["outputs"]
        still = bool(outs.get("still", True))
        video = bool(outs.get("video", False))
        frames = bool(outs.get("frames", False))
        still_at = cfg.simulation.duration if (still and not video and not frames) else None
        render = still or video or frames
        if timeout:
            me = threading.get_ident()

            def fire():
                with lock:
                    if not state["done"]:
                        state["fired"] = True
                        _raise_in(me, CellTimeout)

            timer = threading.Timer(float(timeout), fire)
            timer.daemon = True
            timer.start()
        try:
            summary = run(cfg, out_dir=out, render=render, frames=frames, video=video, still_at=still_at,
                          progress=False, log=lambda msg: None, checkpoint_every=0)
            with lock:
                state["done"] = True
            row["status"] = "ok"
            if still and (video or frames):
                _still_from_video(out)
        except CellTimeout:
            with lock:
                state["done"] = True
            row["status"] = "timeout"
            row["error"] = f"ran past the cell time limit of {timeout:g} s"
        except BaseException as e:  # noqa: BLE001 (a cell's error is its row's, never the sweep's)
            with lock:
                state["done"] = True
            if state["fired"]:
                row["status"], row["error"] = "timeout", f"ran past the cell time limit of {timeout:g} s"
            else:
                row["error"] = _one_line(e)
            if isinstance(e, (KeyboardInterrupt, SystemExit)):
                shutil.rmtree(scratch, ignore_errors=True)
                raise
    except CellTimeout:  # fired between run() returning and the lock
        row["status"], row["error"] = "timeout", f"ran past the cell time limit of {timeout:g} s"
    except Exception as e:  # noqa: BLE001
        row["error"] = _one_line(e)
    finally:
        if timer is not None:
            timer.cancel()
    summary_path = out / "summary.json"
    if summary_path.is_file():
        try:
            s = json.loads(summary_path.read_text())
            for k in SUMMARY_COLUMNS:
                row[k] = s.get(k)
            if row["status"] == "ok" and s.get("error"):
                row["status"], row["error"] = "failed", s["error"]
        except Exception:
            pass
    if row["status"] == "ok":
        row["outcome"] = outcome_class(row.get("fragments_final"))
    row["wall_time_s"] = time.perf_counter() - t0
    files = {}
    if out.is_dir():
        for p in sorted(out.rglob("*")):
            if p.is_file() and not p.is_symlink():
                files[str(p.relative_to(out))] = p.read_bytes()
    shutil.rmtree(scratch, ignore_errors=True)
    return {"row": row, "files": files}
