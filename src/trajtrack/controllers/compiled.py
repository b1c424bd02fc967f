"""NLP solvers on compiled code (issues #9, #10).

CasADi writes C for the functions a solver calls (objective, rows, their derivatives, the
Lagrangian's Hessian); the system C compiler builds it once into a shared library, cached
as ``nlp-<hash>.so`` in :func:`~trajtrack.fileio.cache_dir` by a hash of the source, the
compiler and its flags; the solver is then loaded from that library. It gives the same
iterates as CasADi's virtual machine, 1.2–1.5 times faster a step
(benchmarks/results/cec.md). ``"auto"`` compiles when a C compiler is found ($CC, else gcc,
cc or clang on the PATH) and $TRAJTRACK_COMPILE is not "0"; a failed compile then warns
once and keeps the virtual machine.

The hybrid's NLP calls its value through the C kernel of
:mod:`~trajtrack.controllers.value_kernel` (built here the same way, ``value-kernel-<hash>.so``),
not CasADi's B-spline Functions, whose table C would repeat in every derivative (about
500 MB on cluttered).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path
from typing import Sequence

import casadi as ca

from ..errors import ConfigError
from ..fileio import cache_dir, remove_stale
from ..progress import bar

ENV = "TRAJTRACK_COMPILE"
FLAGS = ("-O1", "-shared", "-fPIC")   # -O1: about 5 s for cluttered's NLP; -O2 took 17 s and was no faster
NAME = "trajtrack_nlp"                # the generated file's name (its symbols' prefix), fixed for the hash


def c_compiler() -> str | None:
    """The C compiler's path: $CC (its first word), else gcc, cc or clang; None if none."""
    cc = os.environ.get("CC", "").split()
    names = cc[:1] or ["gcc", "cc", "clang"]
    return next((path for path in map(shutil.which, names) if path), None)


def compile_wanted(option: bool | str) -> bool:
    """Whether to compile under the ``compiled`` option (True, False or "auto"); True without
    a compiler raises ConfigError naming the option."""
    if option == "auto":
        return os.environ.get(ENV, "1") != "0" and c_compiler() is not None
    if option and c_compiler() is None:
        raise ConfigError("compiled", "no C compiler found: set CC or install gcc, or use compiled=false")
    return bool(option)


def _source(solver: ca.Function) -> str:
    """The C source of the functions ``solver`` calls (its oracle and their derivatives)."""
    gen = ca.CodeGenerator(NAME, {})
    gen.add(solver.oracle())
    for name in solver.get_function():
        gen.add(solver.get_function(name))
    return gen.dump()


def libraries(sources: Sequence[str], stem: str = "nlp", what: str = "the NLP") -> list[Path | Exception]:
    """The shared library ``<stem>-<hash>.so`` of each C source, or the error that kept it from
    being built (RuntimeError with the compiler's last line, or OSError). The missing ones are
    compiled side by side into the cache (``what`` names them on the progress bar); each is
    written whole or not at all (compiled to a temporary beside it, then os.replace)."""
    folder, cc = cache_dir(), c_compiler()
    if cc is None:
        return [RuntimeError("no C compiler found")] * len(sources)
    out: list[Path | Exception] = []
    jobs: dict[Path, tuple[subprocess.Popen, Path, Path]] = {}
    try:
        folder.mkdir(parents=True, exist_ok=True)
        remove_stale(folder, f".{stem}-*.tmp*")
        for source in sources:
            key = hashlib.sha256("\n".join([ca.__version__, cc, *FLAGS, source]).encode()).hexdigest()
            path = folder / f"{stem}-{key[:24]}.so"
            out.append(path)
            if path.is_file() or path in jobs:
                continue
            fd, name = tempfile.mkstemp(dir=folder, prefix=f".{path.stem}.", suffix=".tmp.c")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(source)
            c_file = Path(name)
            so_file = c_file.with_suffix(".so")
            jobs[path] = (subprocess.Popen([cc, *FLAGS, str(c_file), "-o", str(so_file)], stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, text=True), c_file, so_file)
        with bar(len(jobs), f"compiling {what} (once; cached)", "library", enabled=bool(jobs), delay=0.5) as done:
            for path, (proc, _, so_file) in jobs.items():
                text, _ = proc.communicate()
                done.update()
                if proc.returncode == 0:
                    os.chmod(so_file, 0o644)
                    os.replace(so_file, path)
                else:
                    lines = text.strip().splitlines() or [f"exit status {proc.returncode}"]
                    out = [RuntimeError(lines[-1]) if p == path else p for p in out]
    except OSError as exc:                     # the libraries already built stay usable
        out = [p if isinstance(p, Path) and p.is_file() else exc for p in out] + [exc] * (len(sources) - len(out))
    finally:
        for proc, c_file, so_file in jobs.values():
            if proc.poll() is None:            # interrupted: stop the compiler
                proc.kill()
                proc.wait()
            c_file.unlink(missing_ok=True)
            so_file.unlink(missing_ok=True)
    return out


def compiled_solvers(solvers: Sequence[ca.Function], plugins: Sequence[str], options: Sequence[dict],
                     strict: bool) -> list[ca.Function]:
    """Each nlpsol of ``solvers`` (of ``plugins``) loaded from its compiled library with its
    ``options`` (``expand`` set False: nothing is left to expand). One that cannot be built:
    with ``strict`` a ConfigError naming ``compiled``, else a warning and the solver itself."""
    out = []
    for solver, plugin, opts, path in zip(solvers, plugins, options, libraries([_source(s) for s in solvers])):
        if isinstance(path, Exception):
            if strict:
                raise ConfigError("compiled", f"could not compile the NLP: {path}") from None
            warnings.warn(f"trajtrack: could not compile the NLP ({path}); solving without compiled code",
                          RuntimeWarning, stacklevel=3)
            out.append(solver)
        else:
            out.append(ca.nlpsol(solver.name(), plugin, str(path), {**opts, "expand": False}))
    return out
