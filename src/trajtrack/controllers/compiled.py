"""NLP solvers on compiled code (issues #9, #10).

CasADi writes C for the functions a solver calls (objective, rows, their derivatives, the
Lagrangian's Hessian); the system C compiler builds it once into a shared library, cached
as ``nlp-<hash>.so`` in :func:`~trajtrack.fileio.cache_dir` by a hash of the source, the
compiler and its flags, and trusted only with a record of that hash and of its bytes
(:mod:`~trajtrack.artefacts`); the solver is then loaded from that library. It gives the same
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
import time
import warnings
from pathlib import Path
from typing import Sequence

import casadi as ca

from .. import artefacts
from ..errors import ConfigError
from ..progress import bar

ENV = "TRAJTRACK_COMPILE"
FLAGS = ("-shared", "-fPIC")
GENERATED = "-Og"    # optimisation level of CasADi's generated code (long straight-line functions)
KERNEL = "-O1"       # and of hand-written loops (the value kernel)
NAME = "trajtrack_nlp"                # the generated file's name (its symbols' prefix), fixed for the hash


def c_compiler() -> str | None:
    """The C compiler's path: $CC (its first word), else gcc, cc or clang; None if none."""
    cc = os.environ.get("CC", "").split()
    names = cc[:1] or ["gcc", "cc", "clang"]
    return next((path for path in map(shutil.which, names) if path), None)


def build_context() -> list[str]:
    """What decides how a build compiles, besides its source: the compiler ($CC), the
    ``TRAJTRACK_COMPILE`` switch and the cache folder (for an in-process memo of builds)."""
    return [os.environ.get("CC", ""), os.environ.get(ENV, ""), str(artefacts.cache_dir())]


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


_COMPILING = [0.0]   # seconds this process has spent compiling


def compile_seconds() -> float:
    """Seconds this process has spent compiling C libraries (what a build's
    ``compile_time_s`` is the growth of)."""
    return _COMPILING[0]


def libraries(sources: Sequence[str], stem: str = "nlp", what: str = "the NLP",
              level: str = GENERATED) -> list[Path | Exception]:
    """The shared library ``<stem>-<hash>.so`` of each C source compiled at optimisation
    ``level`` (the hash of the source, the compiler and its flags), or the error that kept
    it from being built (RuntimeError with the compiler's last line, or OSError). A library
    is used only if :func:`~trajtrack.artefacts.trusted` (its record names this hash and the
    SHA-256 of its bytes); the others are compiled side by side in a private temporary
    folder (``what`` names them on the progress bar) and published into the cache or, where
    it cannot be written, into this process's own folder (:func:`~trajtrack.artefacts.store`)."""
    cc = c_compiler()
    if cc is None:
        return [RuntimeError("no C compiler found")] * len(sources)
    flags = (level, *FLAGS)
    keys = [hashlib.sha256("\n".join([ca.__version__, cc, *flags, source]).encode()).hexdigest() for source in sources]
    names = [f"{stem}-{key[:24]}.so" for key in keys]
    found: dict[str, Path | Exception | None] = {name: artefacts.find(name, key) for name, key in zip(names, keys)}
    todo = {name: (key, source) for name, key, source in zip(names, keys, sources) if found[name] is None}
    if todo:
        try:
            folder = artefacts.store(private=True)
            with artefacts.workspace(folder) as work:
                found.update(_compile([cc, *flags], todo, work, folder, what))
        except OSError as exc:                 # the libraries already published stay usable
            found.update({name: artefacts.find(name, key) or exc for name, (key, _) in todo.items()})
    return [found[name] for name in names]


def _compile(command: list[str], todo: dict[str, tuple[str, str]], work: Path, folder: Path,
             what: str) -> dict[str, Path | Exception]:
    """Compile each library ``name: (key, source)`` of ``todo`` in ``work`` with ``command``
    (the compiler and its flags), all at once, and publish each that builds into
    ``folder``; its path there, or the compiler's error."""
    jobs: dict[str, subprocess.Popen] = {}
    out: dict[str, Path | Exception] = {}
    t0 = time.perf_counter()
    try:
        for name, (key, source) in todo.items():
            c_file = work / f"{name}.c"
            c_file.write_text(source, encoding="utf-8")
            jobs[name] = subprocess.Popen([*command, str(c_file), "-o", str(work / name)],
                                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        kept = "once; cached" if folder == artefacts.cache_dir() else "for this process: the cache cannot be written"
        with bar(len(jobs), f"compiling {what} ({kept})", "library", delay=0.5) as done:
            for name, proc in jobs.items():
                text, _ = proc.communicate()
                done.update()
                if proc.returncode == 0:
                    artefacts.publish(work / name, folder / name, todo[name][0])
                    out[name] = folder / name
                else:
                    lines = text.strip().splitlines() or [f"exit status {proc.returncode}"]
                    out[name] = RuntimeError(lines[-1])
    finally:
        for proc in jobs.values():
            if proc.poll() is None:            # interrupted: stop the compiler
                proc.kill()
                proc.wait()
        _COMPILING[0] += time.perf_counter() - t0
    return out


def compiled_solvers(solvers: Sequence[ca.Function], plugins: Sequence[str], options: Sequence[dict],
                     strict: bool) -> list[ca.Function]:
    """Each nlpsol of ``solvers`` (of ``plugins``) loaded from its compiled library with its
    ``options`` (``expand`` set False: nothing is left to expand). One that cannot be built:
    with ``strict`` a ConfigError naming ``compiled``, else a warning and the solver itself."""
    out = []
    paths = libraries([_source(s) for s in solvers], level=GENERATED)
    for solver, plugin, opts, path in zip(solvers, plugins, options, paths):
        if isinstance(path, Exception):
            if strict:
                raise ConfigError("compiled", f"could not compile the NLP: {path}") from None
            warnings.warn(f"could not compile the NLP ({path}); solving without compiled code",
                          RuntimeWarning, stacklevel=3)
            out.append(solver)
        else:
            out.append(ca.nlpsol(solver.name(), plugin, str(path), {**opts, "expand": False}))
    return out
