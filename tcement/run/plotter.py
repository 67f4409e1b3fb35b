"""The plots of a run drawn by a helper process (``tcement run`` on the command line): it starts
when the run starts and imports matplotlib on another core while the run builds and steps, then
draws the metrics it is sent at the end while the run writes its other files. If the helper
cannot start, fails or takes too long, the run draws the plots itself, as before."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

#: Seconds the run waits for the helper's plots before drawing them itself.
WAIT_S = 120.0


class BackgroundPlots:
    """A plot helper process (see the module doc); ``start()`` returns None when it cannot run."""

    def __init__(self, proc):
        self.proc = proc
        self.sent = False

    @classmethod
    def start(cls):
        root = str(Path(__file__).resolve().parents[2])  # the folder holding this tcement package
        code = f"import sys; sys.path.insert(0, {root!r}); from tcement.plots import serve; sys.exit(serve())"
        try:
            proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        except OSError:
            return None
        return cls(proc)

    def send(self, rows: list, out, title: str) -> bool:
        """Hand the metrics to the helper (it draws while the caller goes on)."""
        try:
            self.proc.stdin.write(json.dumps({"rows": rows, "out": str(out), "title": title}).encode())
            self.proc.stdin.close()
        except (OSError, ValueError):
            return False
        self.proc.stdin = None  # closed: communicate() must not flush it again
        self.sent = True
        return True

    def wait(self, timeout: float = WAIT_S) -> str | None:
        """None once the plots are written; else why not (the caller then draws them itself)."""
        if not self.sent:
            self.cancel()
            return "the helper did not get the metrics"
        try:
            _, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.cancel()
            return f"the helper took more than {timeout:g} s"
        if self.proc.returncode != 0:
            lines = (err or b"").decode(errors="replace").strip().splitlines()
            return lines[-1] if lines else f"the helper exited with {self.proc.returncode}"
        return None

    def cancel(self) -> None:
        """Stop the helper if it still runs (the run was interrupted or needs no plots)."""
        if self.proc.poll() is None:
            self.proc.kill()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        for f in (self.proc.stdin, self.proc.stderr):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass
