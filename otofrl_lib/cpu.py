"""numpy's kernels pinned to the same ones on every x86-64 CPU, so that the simulator's bytes do not depend on it.

numpy chooses its kernels by CPU when it is first imported. With AVX-512 its float64 ``sin``, ``cos``,
``arctan2`` and ``exp`` are Intel's SVML; without it they are the C library's, and the two differ in the
last bit for some inputs (numpy/numpy#23523). The simulator feeds these into ORCA and the observations, so
an episode, a dataset's bytes and a checkpoint's replay memory used to depend on the machine. Switching off
numpy's AVX-512 targets leaves the C library's kernels everywhere (checked against ``math`` in
``tests/test_cpu.py``). It has to happen before numpy is imported: ``otofrl_lib`` does it at its own import,
and the ``otofrl`` kernel's spec (Makefile) sets the variable for notebooks that import numpy first.
"""

import os
import sys

VARIABLE = "NPY_DISABLE_CPU_FEATURES"
AVX512_TARGETS = ("X86_V4", "AVX512_ICL", "AVX512_SPR")  # numpy 2.4's dispatch targets above AVX2


def pin_numpy_kernels() -> None:
    """Add ``AVX512_TARGETS`` to numpy's disabled features if numpy is not imported yet; then check."""
    if "numpy" not in sys.modules:
        disabled = os.environ.get(VARIABLE, "").split()
        os.environ[VARIABLE] = " ".join(disabled + [t for t in AVX512_TARGETS if t not in disabled])
    require_pinned_numpy()


def require_pinned_numpy() -> None:
    """Raise if numpy runs an AVX-512 kernel here (it was imported before the pin, without the variable)."""
    from numpy._core._multiarray_umath import __cpu_features__  # numpy's dispatch table, after the variable

    active = [target for target in AVX512_TARGETS if __cpu_features__.get(target)]
    if active:
        raise RuntimeError(f"numpy was imported with its AVX-512 kernels on ({', '.join(active)}), whose float64 "
                           "sin, cos and exp round otherwise than on other CPUs, so the simulator would not give "
                           f"its bytes: import otofrl_lib before numpy (and torch, which imports it), or set "
                           f"{VARIABLE}='{' '.join(AVX512_TARGETS)}' in the environment")  # fmt: skip
