"""The simulator's transcendental functions, from the C library, so that their bits do not depend on the CPU.

numpy chooses its float64 ``sin``, ``cos``, ``arctan2``, ``exp`` and ``power`` kernels by CPU when it is
imported: Intel's SVML where the CPU has AVX-512, the C library's elsewhere, and the two differ in the last
bit for some inputs (numpy/numpy#23523). The simulator feeds these into ORCA and the observations, so through
numpy an episode, a dataset's bytes and an online run's replay would depend on the machine. Python's ``math``
calls the C library's scalar functions whatever numpy dispatches and whatever was imported first, so these
element-wise versions give the same bits on every x86-64 CPU (``tests/test_libm.py``). Square roots and
arithmetic need nothing of the kind: IEEE 754 rounds them correctly everywhere.
"""

from __future__ import annotations

import math

import numpy as np

_SIN = np.frompyfunc(math.sin, 1, 1)
_COS = np.frompyfunc(math.cos, 1, 1)
_EXP = np.frompyfunc(math.exp, 1, 1)
_ATAN2 = np.frompyfunc(math.atan2, 2, 1)
_POW = np.frompyfunc(math.pow, 2, 1)


def _as_float64(values) -> np.ndarray:
    """``frompyfunc``'s object array (or Python float, for scalars) as float64, shape kept."""
    return np.asarray(values, dtype=np.float64)


def sin(x) -> np.ndarray:
    return _as_float64(_SIN(x))


def cos(x) -> np.ndarray:
    return _as_float64(_COS(x))


def exp(x) -> np.ndarray:
    return _as_float64(_EXP(x))


def arctan2(y, x) -> np.ndarray:
    """The angle of (x, y), element-wise with broadcasting, as ``np.arctan2(y, x)``."""
    return _as_float64(_ATAN2(y, x))


def power(base, exponent) -> np.ndarray:
    """``base ** exponent`` element-wise with broadcasting, as ``np.power``."""
    return _as_float64(_POW(base, exponent))
