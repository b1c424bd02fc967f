"""Honest interrupts: a Ctrl-C (SIGINT) or a SIGTERM ends the run even when a native solver
swallows it.

CasADi's solvers poll Python for signals during a solve; called through
``Function.call``, a SIGINT then stops the solve (which may still report success) and the
KeyboardInterrupt is lost, so the run would go on with an altered step (CEC's buffered
solves, :class:`~trajtrack.controllers.cec_nlp.Solver`, raise it again). Inside
:func:`catching_sigint` a SIGINT (in the command's process a SIGTERM too) sets a flag
and raises KeyboardInterrupt, and :func:`check` (called by the simulator after every
controller call) raises KeyboardInterrupt whenever the flag is set, swallowed or not.
:func:`exit_status` is the command's status then: 130 after SIGINT, 143 after SIGTERM
(128 + the signal's number).

:func:`phase` writes a marker line under ``TRAJTRACK_PHASES=1``, for tests that time a
signal to a phase of a command instead of a fixed delay.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from contextlib import contextmanager
from typing import Iterator

PHASES_ENV = "TRAJTRACK_PHASES"
DEFAULTS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}  # Python's own

_pending = threading.Event()
# the last signal caught; the signals the guard holds; whether a guard is in place
_state: dict = {"signal": signal.SIGINT, "held": (), "active": False}


def _on_signal(signum, frame) -> None:
    _state["signal"] = signum
    _pending.set()
    for s in _state["held"]:   # one interrupt is enough: let the unwinding run
        signal.signal(s, signal.SIG_IGN)
    raise KeyboardInterrupt


def _unraisable(hook):
    """``sys.unraisablehook`` that drops the KeyboardInterrupt of a caught signal which
    fired where Python cannot raise (a weakref callback, ``__del__``): the flag already
    carries it to :func:`check`. Anything else goes to ``hook``."""
    def quiet(unraisable) -> None:
        if not (issubclass(unraisable.exc_type, KeyboardInterrupt) and _pending.is_set()):
            hook(unraisable)
    return quiet


@contextmanager
def catching_sigint(program: bool = False) -> Iterator[None]:
    """Within the block, SIGINT (and for a ``program``, the command's own process, also
    SIGTERM) sets the interrupt flag and raises KeyboardInterrupt; any further signal is
    ignored until the block ends, so clean-up is not cut short. A KeyboardInterrupt that
    fires where Python cannot raise it (an import lock's weakref callback) is not printed:
    the flag carries it.

    Installed only from the main thread and only over Python's default handler of each
    signal (a handler of the caller's own is left alone); nested use is a no-op. The flag
    is cleared on entry and kept on exit, so a caller can still ask :func:`interrupted`.
    On exit the previous handlers come back, except for a ``program`` that was
    interrupted: it goes on ignoring the signals while it exits.
    """
    wanted = (signal.SIGINT, signal.SIGTERM) if program else (signal.SIGINT,)
    held = tuple(s for s in wanted if signal.getsignal(s) is DEFAULTS[s])
    if threading.current_thread() is not threading.main_thread() or signal.SIGINT not in held:
        yield
        return
    _pending.clear()
    _state["held"], _state["active"] = held, True
    previous = {s: signal.signal(s, _on_signal) for s in held}
    hook, sys.unraisablehook = sys.unraisablehook, _unraisable(sys.unraisablehook)
    try:
        yield
    finally:
        _state["held"], _state["active"] = (), False
        if not (program and _pending.is_set()):
            sys.unraisablehook = hook
            for s, handler in previous.items():
                signal.signal(s, handler)


def interrupted() -> bool:
    """Whether a SIGINT or SIGTERM arrived inside the last :func:`catching_sigint` block."""
    return _pending.is_set()


def exit_status() -> int:
    """The exit status of a command ended by the last signal caught: 128 + its number."""
    return 128 + int(_state["signal"])


def check() -> None:
    """Within a :func:`catching_sigint` block, raise KeyboardInterrupt if a signal arrived
    in it (even one a native solver swallowed); outside one, do nothing (a signal there is
    Python's own KeyboardInterrupt, and an earlier block's flag is history)."""
    if _state["active"] and _pending.is_set():
        raise KeyboardInterrupt


def phase(name: str) -> None:
    """Write ``trajtrack: phase NAME`` to stderr when $TRAJTRACK_PHASES is set (tests only)."""
    if os.environ.get(PHASES_ENV):
        print(f"trajtrack: phase {name}", file=sys.stderr, flush=True)
