"""OTOFRL: offline-to-online RL for social robot navigation (a reproduction).

Importing the package registers ``OTOFRL/CircleCrossing-v0`` with gymnasium, for
``gymnasium.make`` and ``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``.

It may be imported after numpy, torch or gymnasium: the simulator's bits do not depend on numpy's kernels
(``otofrl_lib.sim.libm``).
"""

import gymnasium

ENV_ID = "OTOFRL/CircleCrossing-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="otofrl_lib.sim.env:CircleCrossingEnv",
        vector_entry_point="otofrl_lib.sim.env:CircleCrossingVectorEnv",
        disable_env_checker=False,
    )
