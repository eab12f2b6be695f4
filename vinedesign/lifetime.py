"""Every process the tool starts ends with it, whatever signal stops it.

Python's default action for SIGTERM (a service manager, a test harness, ``kill``) and SIGHUP (a
closed terminal) ends the process at once: no ``finally`` runs, so a worker process, an
emulator or a simulated board it started is left running, and so is multiprocessing's resource
tracker (it waits for every process holding its pipe). Two parts close that gap:

* :func:`stop_on_signals` turns SIGTERM and SIGHUP into :class:`Stopped`, a
  ``KeyboardInterrupt``, inside a long-running command, so they unwind like Ctrl-C: the
  command's ``finally`` stops what it started (and a board is told to stop moving);
* :func:`die_with_parent` (and :func:`worker_init`, the web worker's initializer) makes a child
  exit by itself when the process that started it is gone, even after SIGKILL, which no handler
  sees: the kernel's parent-death signal on Linux, and a thread polling the parent's pid.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Iterator

#: Signals that stop a long-running command cleanly (SIGINT already raises KeyboardInterrupt).
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))
#: How often a child looks for its parent (s): the longest it outlives it.
PARENT_POLL_S = 0.5


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived: unwind as Ctrl-C does. ``signum`` is the signal's number."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise_stopped(signum, frame) -> None:
    raise Stopped(signum)


@contextlib.contextmanager
def stop_on_signals(signals: tuple[int, ...] = STOP_SIGNALS) -> Iterator[None]:
    """Within the block, ``signals`` raise :class:`Stopped` in the main thread (elsewhere, or
    when signals cannot be set, the block runs unchanged); the old handlers come back after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {}
    try:
        for s in signals:
            old[s] = signal.signal(s, _raise_stopped)
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def exit_with_parent(poll_s: float = PARENT_POLL_S) -> threading.Thread:
    """Start a daemon thread that ends this process (exit 0, no cleanup left to a dead parent)
    as soon as its parent process is gone (its parent pid changes: it was re-parented)."""
    parent = os.getppid()

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent:
                os._exit(0)

    t = threading.Thread(target=watch, name="exit-with-parent", daemon=True)
    t.start()
    return t


def die_with_parent(parent: int) -> None:
    """End this process when ``parent`` (the pid of the process that started it) is gone: at
    once if it is gone already; on Linux by the parent-death signal (SIGTERM, sent by the kernel
    even while this process is busy in C code that holds the GIL, where a Python thread cannot
    run); everywhere by :func:`exit_with_parent`'s polling thread as well. The parent-death
    signal follows the thread that started the child: use it for children started by a thread
    that lives as long as its process (the main thread, an event loop's)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        PR_SET_PDEATHSIG = 1
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the polling thread alone
        pass
    if os.getppid() != parent:
        os._exit(0)
    exit_with_parent()


def worker_init(parent: int) -> None:
    """Initializer of a worker process (the web page's check worker; ``parent`` is the server's
    pid): Ctrl-C reaches the whole process group, and the server stops its workers itself, so
    SIGINT is ignored; and the worker ends when the server is gone, however it ended."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def stoppable(command):
    """A command handler run inside :func:`stop_on_signals` (SIGTERM and SIGHUP end it as Ctrl-C
    does: its ``finally`` blocks run and the CLI reports "interrupted", exit 130)."""

    def run(*args, **kwargs):
        with stop_on_signals():
            return command(*args, **kwargs)

    run.__name__, run.__doc__, run.__wrapped__ = command.__name__, command.__doc__, command
    return run
