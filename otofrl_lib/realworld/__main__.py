"""``python -m otofrl_lib.realworld evaluate --trajectories FILE --method NAME``: a trained method among
the recorded pedestrians of any ETH/UCY file, every Table II metric printed as JSON on the last line.

The windows, the robot's start and goal, and the observation's padding follow ``params.yaml``'s
``realworld`` section (``--windows`` and ``--seed`` override it); the method is rebuilt from its
tracked checkpoint by the method registry.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from otofrl_lib import methods
from otofrl_lib.config import Params, validate
from otofrl_lib.paths import repo_root
from otofrl_lib.realworld.ethucy import TrajectoryFileError
from otofrl_lib.realworld.replay import evaluate_replay, recorded_crowd


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m otofrl_lib.realworld", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    evaluate = commands.add_parser("evaluate", help="a method's Table II metrics among recorded pedestrians")
    evaluate.add_argument("--trajectories", required=True, help="an ETH/UCY text file (frame, id, x, y)")
    evaluate.add_argument("--method", required=True, help=f"one of: {', '.join(methods.METHODS)}")
    evaluate.add_argument("--windows", type=int, help="episodes (default: params.yaml realworld.windows)")
    evaluate.add_argument("--seed", type=int, help="seed of the windows (default: params.yaml realworld.seed)")
    args = parser.parse_args(argv)
    params = Params.load(repo_root() / "params.yaml")
    overrides = {k: v for k, v in (("windows", args.windows), ("seed", args.seed)) if v is not None}
    rw, sim = validate(dataclasses.replace(params.realworld, **overrides), "realworld"), params.sim
    try:
        policy = methods.load_policy(args.method)
        world = recorded_crowd(args.trajectories, rw, sim)
    except (TrajectoryFileError, FileNotFoundError, ValueError) as err:
        parser.error(str(err))
    result = evaluate_replay(policy, world, sim, progress=False)
    print(
        json.dumps(
            {
                "method": args.method,
                "trajectories": args.trajectories,
                "windows": len(world.windows),
                "seed": rw.seed,
                "summary": result.summary,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
