"""numpy's kernels pinned alike on every x86-64 CPU (otofrl_lib.cpu), so the simulator's bytes do not vary."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest
from numpy._core import _multiarray_umath

from otofrl_lib import cpu


def test_numpys_float64_transcendentals_are_the_c_librarys():
    """With AVX-512 on, numpy's SVML kernels differ from libm (Python's ``math``) in the last bit for some
    of these inputs; pinned, every CPU gives libm's bytes. [-10, 10] holds what the simulator and the
    value policies' action set pass them (angles in [-pi, pi], coordinates, exponents in (0, 1])."""
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-10.0, 10.0, (2, 20_000))
    for name, numpy_f, libm_f in [("sin", np.sin, math.sin), ("cos", np.cos, math.cos), ("exp", np.exp, math.exp)]:
        np.testing.assert_array_equal(numpy_f(x), [libm_f(v) for v in x], err_msg=name)
    np.testing.assert_array_equal(np.arctan2(y, x), [math.atan2(b, a) for a, b in zip(x, y)], err_msg="arctan2")


def test_importing_the_package_adds_the_avx512_targets_to_the_variable_and_keeps_the_users():
    env = {k: v for k, v in os.environ.items() if k != cpu.VARIABLE} | {cpu.VARIABLE: "AVX512_SPR"}
    script = "import os, otofrl_lib; print(os.environ['NPY_DISABLE_CPU_FEATURES'])"
    shown = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert shown.stdout.split() == ["AVX512_SPR", "X86_V4", "AVX512_ICL"]
    assert "AVX512" not in shown.stderr  # numpy accepted the names (no ImportWarning), on this CPU or not


def test_numpy_imported_first_with_avx512_on_is_refused_with_the_variable_named(monkeypatch):
    """On an AVX-512 CPU numpy imported before otofrl_lib, without the variable, reports X86_V4 on."""
    monkeypatch.setitem(_multiarray_umath.__cpu_features__, "X86_V4", True)
    with pytest.raises(RuntimeError, match=r"AVX-512 kernels on \(X86_V4\).*NPY_DISABLE_CPU_FEATURES='X86_V4 "
                                           r"AVX512_ICL AVX512_SPR'"):  # fmt: skip
        cpu.require_pinned_numpy()
    monkeypatch.setitem(_multiarray_umath.__cpu_features__, "X86_V4", False)
    cpu.require_pinned_numpy()


def test_the_notebooks_kernel_sets_the_variable_before_their_first_import_of_numpy():
    from jupyter_client.kernelspec import get_kernel_spec

    assert get_kernel_spec("otofrl").env.get(cpu.VARIABLE, "").split() == list(cpu.AVX512_TARGETS)
