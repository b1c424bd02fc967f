"""Honest interrupts: a Ctrl-C ends the run even when a native solver swallows it.

CasADi's solvers poll Python for signals during a solve; called through
``Function.call``, a SIGINT then stops the solve (which may still report success) and the
KeyboardInterrupt is lost, so the run would go on with an altered step (CEC's buffered
solves, :class:`~trajtrack.controllers.cec_nlp.Solver`, raise it again). Inside
:func:`catching_sigint` a SIGINT also sets a flag, and
:func:`check` (called by the simulator after every controller call) raises
KeyboardInterrupt whenever the flag is set, swallowed or not.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

_pending = threading.Event()


def _on_sigint(signum, frame) -> None:
    _pending.set()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # one interrupt is enough: let the unwinding run
    raise KeyboardInterrupt


@contextmanager
def catching_sigint(program: bool = False) -> Iterator[None]:
    """Within the block, SIGINT sets the interrupt flag and raises KeyboardInterrupt; any
    further SIGINT is ignored until the block ends, so clean-up is not cut short.

    Installed only from the main thread and only over Python's default handler (a
    handler of the caller's own is left alone); nested use is a no-op. The flag is
    cleared on entry and kept on exit, so a caller can still ask :func:`interrupted`.
    On exit the previous handler comes back, except for a ``program`` that was
    interrupted: it goes on ignoring SIGINT while it exits.
    """
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield
        return
    _pending.clear()
    previous = signal.signal(signal.SIGINT, _on_sigint)
    try:
        yield
    finally:
        if not (program and _pending.is_set()):
            signal.signal(signal.SIGINT, previous)


def interrupted() -> bool:
    """Whether a SIGINT arrived inside the last :func:`catching_sigint` block."""
    return _pending.is_set()


def check() -> None:
    """Raise KeyboardInterrupt if a SIGINT arrived (even one a native solver swallowed)."""
    if _pending.is_set():
        raise KeyboardInterrupt
