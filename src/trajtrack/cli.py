"""The ``trajtrack`` command: a thin layer over the Python API (its parser in
:mod:`trajtrack.cli_parser`, its commands in :mod:`trajtrack.cli_commands`).

Bad input ends with exit status 2 and one line on stderr naming the field, found before
any work starts: arguments, files and outputs (``--out``) are checked, then Ray starts (with
``--ray``) and the work runs. From the first import on, the command runs inside the
interrupt guard (:mod:`trajtrack.interrupts`): a SIGINT or SIGTERM ends it with one line,
status 130 or 143, having written nothing.
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Any, NoReturn, Sequence

from . import interrupts
from .errors import MOST_PROBLEM, ConfigError, one_line


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input, 130 after SIGINT, 143 after
    SIGTERM).

    The interrupt guard is in place before the parser is built (its imports included). An
    interrupted command prints one line, having written nothing: results are written only
    at the end, each output folder as a whole. Run as the program (no ``argv``), a warning
    is one line on stderr (``trajtrack: warning: ...``), and an interrupted command exits
    at once (:func:`_exit_now`).
    """
    if argv is None:
        warnings.showwarning = _show_warning
    try:
        with interrupts.catching_sigint(program=argv is None):
            interrupts.phase("start")
            return _main(argv)
    except KeyboardInterrupt:
        status = _interrupted()
    except Exception:
        if not interrupts.interrupted():
            raise
        status = _interrupted()   # a signal that surfaced as another error (numpy's ImportError)
    if argv is None:
        _exit_now(status)
    return status


def _main(argv: Sequence[str] | None) -> int:
    from .cli_parser import UsageError, build_parser
    from .controllers import check_name

    try:
        args = build_parser().parse_args(argv)
        if getattr(args, "controller", None) is not None:
            check_name(args.controller, "--controller")
        return args.func(args)
    except Exception as exc:
        if interrupts.interrupted():  # whatever an interrupt left half-way, e.g. a solver
            raise KeyboardInterrupt from None
        if isinstance(exc, (UsageError, ConfigError)):
            print(f"trajtrack: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, OSError):  # e.g. an output folder that cannot be written
            print(f"trajtrack: error: {exc.filename or ''}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        raise


def _show_warning(message: Warning | str, category: type[Warning], filename: str, lineno: int,
                  file: Any = None, line: str | None = None) -> None:
    """A warning as one line, without the source location and line Python adds."""
    print(f"trajtrack: warning: {one_line(message, MOST_PROBLEM)}", file=file or sys.stderr)


def _exit_now(status: int) -> NoReturn:
    """End the process with ``status``, Ray shut down and the streams flushed first, without
    Python's own exit: a KeyboardInterrupt that ended Python code run from native code (a
    solver polling for signals) marks the interpreter, and its exit under ``python -m``
    then ends the process by SIGINT whatever the status."""
    ray = sys.modules.get("ray")
    try:
        if ray is not None and ray.is_initialized():
            ray.shutdown()
    except Exception:  # a Ray that fails to stop does not keep the command from ending
        pass
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def _interrupted() -> int:
    print("trajtrack: interrupted", file=sys.stderr)
    return interrupts.exit_status() if interrupts.interrupted() else 130


if __name__ == "__main__":
    sys.exit(main())
