"""OTOFRL: offline-to-online RL for social robot navigation (a reproduction).

Importing the package registers ``OTOFRL/CircleCrossing-v0`` with gymnasium, for
``gymnasium.make`` and ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``.

numpy's AVX-512 kernels are switched off first (``otofrl_lib.cpu``), before gymnasium imports numpy.
"""

from otofrl_lib import cpu

cpu.pin_numpy_kernels()

import gymnasium  # noqa: E402  (after the pin)

ENV_ID = "OTOFRL/CircleCrossing-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="otofrl_lib.sim.env:CircleCrossingEnv",
        vector_entry_point="otofrl_lib.sim.env:CircleCrossingVectorEnv",
        disable_env_checker=False,
    )
