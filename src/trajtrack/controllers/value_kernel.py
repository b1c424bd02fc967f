"""GPI's value spline in C: the hybrid's tail on compiled code.

:file:`value_kernel.c` evaluates the cubic B-spline of :func:`~trajtrack.controllers.value_tail.value_table`
(the value, its gradient and its Hessian from one set of basis functions) as three CasADi
external functions of z (4,) = (θ̃ rad, p̃x m, Y m, table id). It is compiled once into the
cache like the NLP libraries (:func:`~trajtrack.controllers.compiled.libraries`) and loaded
with its symbols global, so a compiled NLP that calls it finds them; each table is copied
into it and released with its :class:`ValueKernel`. The NLP passes the table id as a
parameter, so one compiled NLP serves every value of its grid's shape. The library is loaded
once a process: a second copy's symbols would be shadowed by the first's.

CasADi's B-spline Functions (:func:`~trajtrack.controllers.value_tail.smooth_spline`) are
the reference: the same values, gradients and Hessians to rounding (tests/test_hybrid.py).
"""

from __future__ import annotations

import ctypes
import functools
import weakref
from pathlib import Path

import casadi as ca
import numpy as np

from .compiled import KERNEL, libraries

SOURCE = Path(__file__).with_name("value_kernel.c")
NAME = "trajtrack_value"


@functools.lru_cache(maxsize=1)
def _library() -> tuple[ctypes.CDLL, str, ca.Function]:
    """The kernel library, compiled (once; cached) and loaded with global symbols, its path and
    its CasADi external function (one for every table: the id is its last input); RuntimeError
    or OSError when it cannot be built or loaded."""
    path = libraries([SOURCE.read_text(encoding="utf-8")], "value-kernel", "the value kernel", KERNEL)[0]
    if isinstance(path, Exception):
        raise path
    lib = ctypes.CDLL(str(path), mode=ctypes.RTLD_GLOBAL)
    array, size = ctypes.POINTER(ctypes.c_double), ctypes.c_longlong
    lib.trajtrack_table_register.argtypes = [array, size, array, size, array, size, array]
    lib.trajtrack_table_register.restype = size
    lib.trajtrack_table_release.argtypes = [size]
    lib.trajtrack_table_release.restype = None
    return lib, str(path), ca.external(NAME, str(path))


class ValueKernel:
    """One cubic B-spline table in the C kernel: ``knots`` per axis (3 arrays, m_d ≥ 8) and
    ``coeffs`` (m_0 − 4, m_1 − 4, m_2 − 4). ``function``: z (4,) = (z_0, z_1, z_2, ``id``) ->
    the spline at z_0..2, with its gradient and Hessian as CasADi derivatives; ``id`` goes
    into the NLP as a parameter. Raises RuntimeError or OSError when the kernel cannot be
    built, ValueError on a table of the wrong shape. A pickled kernel registers its table
    again where it is loaded (another id)."""

    def __init__(self, knots: list[np.ndarray], coeffs: np.ndarray) -> None:
        knots = [np.ascontiguousarray(k, dtype=float) for k in knots]
        coeffs = np.ascontiguousarray(coeffs, dtype=float)
        if coeffs.shape != tuple(len(k) - 4 for k in knots) or min(map(len, knots)) < 8:
            raise ValueError(f"coefficients {coeffs.shape} do not fit knots {[len(k) for k in knots]}")
        self.knots, self.coeffs = knots, coeffs
        lib, _, self.function = _library()
        array = ctypes.POINTER(ctypes.c_double)
        args = [a for k in knots for a in (k.ctypes.data_as(array), len(k))]
        self.id = int(lib.trajtrack_table_register(*args, coeffs.ctypes.data_as(array)))
        if self.id < 0:
            raise RuntimeError("the value kernel could not take another table (memory or its 4096 slots)")
        weakref.finalize(self, lib.trajtrack_table_release, self.id)

    def __getstate__(self) -> dict:
        return {"knots": self.knots, "coeffs": self.coeffs}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["knots"], state["coeffs"])

    def __call__(self, z: ca.SX | ca.MX, table: ca.SX | ca.MX) -> ca.SX | ca.MX:
        """The spline at z (3,) of the table whose id is ``table`` (a symbol or number)."""
        return self.function(ca.vertcat(z, table))
