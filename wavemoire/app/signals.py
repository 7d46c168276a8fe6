"""Ctrl-C and ``kill`` for the command line: SIGINT and SIGTERM stop a command at once, with one line on stderr and
exit status 128 + the signal's number (130, 143), leaving every existing output as it was.

A Python signal handler cannot do this alone under JAX: it runs only between bytecodes of the main thread (not
during a compilation or a long XLA call), the ``KeyboardInterrupt`` it raises can land in a garbage-collection
callback that swallows it (``Exception ignored in _xla_gc_callback``: the command runs on and replaces its output),
and unwinding while XLA's threads compile has ended in a segfault. Blocking the signals and waiting for them in a
thread (``sigwait``) is no cure either: JAX's native threads exist before the command starts, and a signal sent to
the process may land in one of them. So the handlers installed here do nothing themselves; the C-level handler
writes the signal's number to a wake-up pipe (``signal.set_wakeup_fd``) at once, in whichever thread received it,
and one watcher thread, blocked reading that pipe, wakes: it waits for a rename in progress
(:data:`wavemoire.app.io.COMMIT`), removes the temporary files and staging folders being written
(:data:`wavemoire.app.io.PENDING`), prints the line and ends the process with ``os._exit``, which runs no Python
teardown that could race XLA. A resumable tile store keeps the tiles flagged done; the next run resumes it.

At the interpreter's exit the handlers become ``SIG_IGN`` (an ``atexit`` callback, registered before JAX's, so run
after them): the command has finished and its outputs are whole, and Python's finalization would otherwise put back
the default action of every signal that has a Python handler, so that a SIGINT in the last moments of a complete
run killed it (status -2) instead of leaving its own status.
"""

from __future__ import annotations

import atexit
import os
import shutil
import signal
import threading

STOPPING = (signal.SIGINT, signal.SIGTERM)


def _stop(command: str, signum: int) -> None:
    from .io import COMMIT, PENDING, WRITTEN

    COMMIT.acquire()  # never released: the process ends here
    for path in list(PENDING):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            try:
                path.unlink()
            except OSError:
                pass
    name = signal.Signals(signum).name
    done = (f"{', '.join(str(p) for p in WRITTEN)} written whole before it" if WRITTEN else
            "nothing was written (an existing output is as it was)")
    os.write(2, f"wavemoire {command}: stopped by {name}; {done}\n".encode())
    os._exit(128 + signum)


def _ignore_at_exit() -> None:
    """The command is over (module docstring): from here to the end of the process a signal changes nothing."""
    for signum in STOPPING:
        signal.signal(signum, signal.SIG_IGN)


COMMANDS = ("render", "sweep", "optimize", "demo")
_INSTALLED: list[str] = []


def install_for_command() -> None:
    """:func:`install` when this process is the ``wavemoire`` command, called first thing by the package, so that a
    signal during its imports (seconds: JAX, its libraries) stops it the same way: the console script
    (``sys.argv[0]`` ends in ``wavemoire``) or ``python -m wavemoire`` (while ``-m`` locates the package,
    ``sys.argv[0]`` is ``"-m"``). A library import (a notebook, a script, the tests) installs nothing."""
    import sys

    argv = sys.argv or [""]
    if argv[0] == "-m" or os.path.basename(argv[0]) == "wavemoire":
        install(next((a for a in argv[1:2] if a in COMMANDS), ""))


def install(command: str) -> None:
    """Stop the process on SIGINT or SIGTERM (module docstring); once per process (later calls only name the
    command). Call it from the main thread."""
    if _INSTALLED:
        _INSTALLED[0] = command
        return
    _INSTALLED.append(command)
    read, write = os.pipe()
    os.set_blocking(write, False)
    for signum in STOPPING:
        signal.signal(signum, lambda *_: None)  # the watcher acts; a handler in the main thread could deadlock
    signal.set_wakeup_fd(write, warn_on_full_buffer=False)
    atexit.register(_ignore_at_exit)

    def watch():
        while True:
            data = os.read(read, 1)
            if data and data[0] in STOPPING:
                _stop(_INSTALLED[0], data[0])

    threading.Thread(target=watch, name="wavemoire-signals", daemon=True).start()


__all__ = ["install", "install_for_command", "STOPPING", "COMMANDS"]
