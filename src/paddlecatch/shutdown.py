"""Clean shutdown on SIGINT and SIGTERM.

:func:`signals_as_interrupts` makes both signals raise :class:`Interrupted` (a
``KeyboardInterrupt``) in the main thread, once: the ``finally`` blocks on the way
out delete temporary files and end worker processes, and the command exits with
128 + the signal number (130 for Ctrl-C, 143 for SIGTERM). :func:`signals_deferred`
holds the signals back over a few file operations that must not be cut in half
(swapping an output folder in, deleting a temporary one).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

SIGNALS = tuple(s for s in (signal.SIGINT, getattr(signal, "SIGTERM", None)) if s is not None)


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


def _raise_once(signum, _frame) -> None:
    if _State.received is not None:
        return  # already on the way out: let the cleanup finish
    _State.received = signum
    raise Interrupted(signum)


def received() -> int | None:
    """The signal that interrupted this command, or None."""
    return _State.received


def exit_code(exc: KeyboardInterrupt, signum: int | None = None) -> int:
    """128 + the signal number: ``exc``'s, else ``signum``, else SIGINT's (130)."""
    if isinstance(exc, Interrupted):
        return exc.exit_code
    return 128 + (signum or signal.SIGINT)


@contextlib.contextmanager
def signals_as_interrupts() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` inside the block (main thread only;
    elsewhere a no-op); the previous handlers come back after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _State.received = None
    previous = {s: signal.signal(s, _raise_once) for s in SIGNALS}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM wait until the block is done (POSIX; elsewhere a no-op)."""
    block = getattr(signal, "pthread_sigmask", None)
    if block is None or threading.current_thread() is not threading.main_thread():
        yield
        return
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
