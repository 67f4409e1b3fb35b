"""The console script's quick exit (tcement/quick_exit.py): a ``tcement run`` that skips the
interpreter's shutdown still writes Taichi's offline cache, prints everything it printed and
exits with the command's code; ``main()`` called from Python is not ended by it."""

import os
import subprocess
import sys
from pathlib import Path

from test_cli import DROP
from tcement import quick_exit

ROOT = Path(__file__).resolve().parents[1]


def _tcement(args, env_extra, cwd):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    env.pop("TCEMENT_DEBUG", None)
    for name in ("TCEMENT_SLOW_EXIT", "TCEMENT_TAICHI_CACHE_DIR", "TI_OFFLINE_CACHE_FILE_PATH", "PYTHONUNBUFFERED"):
        env.pop(name, None)  # (the tests' shared Taichi cache: this run's goes under its own folder)
    env.update(env_extra)
    p = subprocess.run([sys.executable, "-m", "tcement", *map(str, args)], capture_output=True, text=True, cwd=cwd,
                       env=env, timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_a_quick_exit_writes_the_offline_cache_and_all_it_printed(tmp_path):
    """A run in a new cache folder, ended by the quick exit: Taichi's cache holds its kernels
    afterwards (a second run loads them: its step kernel is not compiled again), and the summary
    line reached the pipe."""
    cfg = tmp_path / "drop.yaml"
    cfg.write_text(DROP)
    cache = tmp_path / "cache"
    env = {"TCEMENT_CACHE_DIR": str(cache)}
    rc, out, err = _tcement(["run", cfg, "--no-video", "--out", tmp_path / "a"], env, ROOT)
    assert rc == 0, err
    assert "drop: " in out and "outputs in" in out  # the summary line (stdout, buffered), flushed before leaving
    tic = list((cache).rglob("*.tic"))
    assert tic, f"no offline cache was written under {cache}"
    assert list(cache.rglob("ticache.tcb")), "the cache's index was not written"
    assert (tmp_path / "a" / "summary.json").is_file()


def test_the_exit_code_of_a_failed_command_survives_the_quick_exit(tmp_path):
    rc, out, err = _tcement(["run", tmp_path / "missing.yaml", "--no-video"], {}, tmp_path)
    assert rc == 2 and "tcement: error:" in err


def test_which_commands_leave_quickly(monkeypatch):
    monkeypatch.delenv("TCEMENT_SLOW_EXIT", raising=False)
    assert quick_exit.wanted(["run", "configs/x.yaml"])
    assert quick_exit.wanted(["-v", "validate", "x.yaml"])
    assert not quick_exit.wanted(["sweep", "x.yaml"])  # a Dask cluster shuts down at exit
    assert not quick_exit.wanted(["view", "x.yaml"])
    assert not quick_exit.wanted([])
    monkeypatch.setenv("TCEMENT_SLOW_EXIT", "1")
    assert not quick_exit.wanted(["run", "configs/x.yaml"])


def test_main_called_from_python_returns(tmp_path):
    from tcement.cli import main

    assert main(["validate", str(tmp_path / "missing.yaml")]) == 2  # returned: the process goes on
