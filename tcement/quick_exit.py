"""Leaving the ``tcement`` command as soon as its work is done.

A process that has loaded Taichi, numpy and the rest spends a quarter to half a second after its
last line in the interpreter's own shutdown (freeing every module and object one by one; measured
on the 2-core AMD EPYC with the medium column's run: 0.25-0.6 s, against 0.03 s this way), time a
user waits for nothing. Once a command has written all its outputs, :func:`leave` does what the
shutdown must do and ends the process at once:

* it flushes the standard streams and the logging handlers;
* it runs the ``atexit`` handlers (tcement's renderer windows, while Taichi still runs, as the
  renderer asks; Taichi's temporary files);
* it closes Taichi's program (``ti.reset``), which writes the offline cache of the kernels
  compiled in this process (the next run loads them instead of compiling);
* then ``os._exit`` with the command's exit code.

Only the console script does this (``tcement.cli.entry``), and only for the commands of
:data:`QUICK_COMMANDS`, which leave no threads, child processes or open files behind; ``main()``
called from Python returns as before. ``TCEMENT_SLOW_EXIT=1`` turns it off.
"""

from __future__ import annotations

import atexit
import logging
import os
import sys

#: Commands that end with every output written and closed, and no worker left running.
QUICK_COMMANDS = ("run", "validate", "export", "atoms")


def wanted(argv) -> bool:
    """Whether the command line ``argv`` (without the program name) runs a command of
    :data:`QUICK_COMMANDS`, and the environment does not ask for the slow exit."""
    if os.environ.get("TCEMENT_SLOW_EXIT", "") not in ("", "0"):
        return False
    command = next((a for a in argv if not a.startswith("-")), None)
    return command in QUICK_COMMANDS


def leave(code: int) -> None:
    """End the process with exit code ``code`` now (see the module doc). Falls back to the
    normal ``sys.exit`` if any of the closing steps fails."""
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
        logging.shutdown()
        atexit._run_exitfuncs()  # (first: tcement's renderer closes its windows while Taichi runs)
        ti = sys.modules.get("taichi")
        if ti is not None:
            ti.reset()  # finalizes the program: the offline cache is written here
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except BaseException:  # noqa: BLE001 (anything odd: leave the normal way)
        sys.exit(code)
    os._exit(int(code) & 0xFF)
