"""Clean shutdown on SIGINT and SIGTERM.

:func:`signals_as_interrupts` makes the first of these signals raise
:class:`Interrupted` (a ``KeyboardInterrupt``) in the main thread: the ``finally``
blocks on the way out delete temporary files and end worker processes, and the
command exits with 128 + the signal number (130 for Ctrl-C, 143 for SIGTERM).

A signal that lands while the main thread is inside a C callback (numba's
compiler calls back into Python from LLVM) raises where nobody can catch it: the
exception is lost. So the first signal also starts a watchdog: unless the main
thread :func:`acknowledge` s the interrupt within :data:`GRACE_S`, the watchdog
runs the registered cleanups (:func:`cleanup_on_exit`) and ends the process
itself. :func:`signals_deferred` keeps both the signals and the watchdog out of
the few file operations that must not be cut in half (swapping an output folder
in, deleting a temporary one).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import ClassVar

SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None)
GRACE_S = 2.0  # s: a lost interrupt is turned into an exit after this


class Interrupted(KeyboardInterrupt):
    """A SIGINT or SIGTERM arrived.

    Attributes:
        signum: the signal number.
    """

    def __init__(self, signum: int) -> None:
        self.signum = signum
        super().__init__(signal.Signals(signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


class _State:
    received: int | None = None
    acknowledged = threading.Event()
    cleanups: ClassVar[list[Callable[[], None]]] = []
    critical = threading.RLock()  # held over operations the watchdog must not cut


def received() -> int | None:
    """The signal that interrupted this command, or None."""
    return _State.received


def acknowledge() -> None:
    """The main thread has the interrupt in hand: the watchdog stands down."""
    _State.acknowledged.set()


def exit_code(exc: KeyboardInterrupt, signum: int | None = None) -> int:
    """128 + the signal number: ``exc``'s, else ``signum``, else SIGINT's (130)."""
    if isinstance(exc, Interrupted):
        return exc.exit_code
    return 128 + (signum or signal.SIGINT)


@contextlib.contextmanager
def cleanup_on_exit(cleanup: Callable[[], None]) -> Iterator[None]:
    """Inside the block, the watchdog runs ``cleanup`` before it ends the process (the
    block's own ``finally`` does the orderly cleanup; ``cleanup`` must be idempotent)."""
    _State.cleanups.append(cleanup)
    try:
        yield
    finally:
        with contextlib.suppress(ValueError):
            _State.cleanups.remove(cleanup)


def _watchdog(signum: int) -> None:
    if _State.acknowledged.wait(GRACE_S):
        return
    with _State.critical:
        if _State.acknowledged.is_set():
            return
        for cleanup in reversed(list(_State.cleanups)):
            with contextlib.suppress(Exception):
                cleanup()
        with contextlib.suppress(Exception):
            sys.stderr.write("\ninterrupted\n")
            sys.stderr.flush()
        os._exit(128 + signum)


def _raise_once(signum, _frame) -> None:
    if _State.received is not None:
        return  # already on the way out: let the cleanup finish
    _State.received = signum
    threading.Thread(target=_watchdog, args=(signum,), daemon=True,
                     name="paddlecatch-shutdown").start()
    raise Interrupted(signum)


def _quiet_lost_interrupts(previous):
    def hook(unraisable) -> None:  # "Exception ignored in a ctypes callback": the watchdog's
        if not isinstance(unraisable.exc_value, Interrupted):
            previous(unraisable)
    return hook


@contextlib.contextmanager
def signals_as_interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block (main thread only;
    elsewhere a no-op); the previous handlers come back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _State.received = None
    _State.acknowledged = threading.Event()
    previous = {s: signal.signal(s, _raise_once) for s in SIGNALS}
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _quiet_lost_interrupts(previous_hook)
    try:
        yield
    finally:
        acknowledge()
        for s, handler in previous.items():
            signal.signal(s, handler)
        sys.unraisablehook = previous_hook


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM (and the watchdog) wait until the block is done (the signals:
    POSIX only)."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None or threading.current_thread() is not threading.main_thread():
        with _State.critical:
            yield
        return
    with _State.critical:
        old = block(signal.SIG_BLOCK, SIGNALS)
        try:
            yield
        finally:
            block(signal.SIG_SETMASK, old)


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """SIGINT ignored inside the block: child processes started in it inherit that, so a
    Ctrl-C at the terminal (sent to the whole process group) reaches only the parent,
    which ends them itself."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
