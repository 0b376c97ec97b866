"""The simulator's transcendental functions come from the C library (otofrl_lib.sim.libm), so its bits do not
depend on numpy's CPU dispatch nor on what was imported first."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from otofrl_lib.sim import libm

# The first 128 episodes of the paper's dataset (params.yaml's sim and dataset sections, batch 128): their
# arrays' SHA-256, as numpy's kernels pinned to the C library's gave them (the code before libm), and as
# numpy's SVML kernels give them on an AVX-512 CPU (what the test must not see).
PINNED_DIGEST = "c00630641d29cdf9b3d1563a8401d3adbe1ab229a731af6d24ad7599be542255"
SVML_DIGEST = "9a0dfefae3a68d3db6e42e9eff4ad8f39e12e826b6a458da5f08f069f9d270e4"

DIGEST_SCRIPT = """
import hashlib
import numpy, torch  # imported before the library, as a user's script would
import yaml
from otofrl_lib.config import dataset_config, sim_config
from otofrl_lib.data import dataset
params = yaml.safe_load(open("params.yaml"))
sim = sim_config(params["sim"])
ds = dataset_config(params["dataset"], n_episodes=128, batch_size=128)
digest = hashlib.sha256()
for episode in dataset.collect(sim, ds, progress=False):
    for key in ("observations", "actions", "rewards"):
        digest.update(numpy.ascontiguousarray(episode[key]).tobytes())
    for key in sorted(episode["infos"]):
        digest.update(numpy.ascontiguousarray(episode["infos"][key]).tobytes())
print(digest.hexdigest())
"""


def _run(script: str, **env) -> str:
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    environment = {k: v for k, v in os.environ.items() if k != "NPY_DISABLE_CPU_FEATURES"} | env
    done = subprocess.run([sys.executable, "-c", script], cwd=root, env=environment, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


@pytest.mark.parametrize("numpy_avx512", ["on", "off"])
def test_the_pinned_dataset_bytes_whatever_numpy_dispatches(numpy_avx512):
    """numpy and torch imported first; numpy's AVX-512 kernels left on (where the CPU has them) or switched off."""
    env = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"} if numpy_avx512 == "off" else {}
    assert _run(DIGEST_SCRIPT, **env) == PINNED_DIGEST != SVML_DIGEST


def test_numpy_then_torch_then_the_library_then_gymnasium_make_and_step():
    script = (
        "import numpy as np, torch, gymnasium as gym, otofrl_lib\n"
        "env = gym.make('OTOFRL/CircleCrossing-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "obs, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))\n"
        "print(obs.shape, np.isfinite(obs).all())\n"
    )
    assert _run(script) == "(5, 13) True"


def test_each_function_is_the_c_librarys_bit_for_bit():
    """Against Python's ``math`` on inputs like the simulator's (angles, coordinates, exponents), shapes kept."""
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-10.0, 10.0, (2, 3, 700))
    for name, libm_f, math_f in [("sin", libm.sin, math.sin), ("cos", libm.cos, math.cos), ("exp", libm.exp, math.exp)]:
        out = libm_f(x)
        assert out.dtype == np.float64 and out.shape == x.shape
        assert out.tobytes() == np.array([[math_f(v) for v in row] for row in x]).tobytes(), name
    angles = libm.arctan2(y, x)
    assert angles.tobytes() == np.array([[math.atan2(b, a) for a, b in zip(r, s)] for r, s in zip(x, y)]).tobytes()
    powers = libm.power(0.99, np.abs(x))
    assert powers.tobytes() == np.array([[0.99**v for v in row] for row in np.abs(x)]).tobytes()
    assert libm.sin(0.5) == math.sin(0.5) and libm.arctan2(1.0, np.array([1.0, -1.0])).shape == (2,)
