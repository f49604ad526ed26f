"""What a rover policy that copies its guide reaches: the ceiling of guide following.

Each rover's action is its observation's ``guide_ux, guide_uy`` (``observation.rover_guide``
with ``observation.rover_approach_m``: the unit vector towards the point 1 m ahead on a grid
route to its goal on its own maps, re-planned every 5 s), from the first step; the scouts walk
the heuristic team's boustrophedon strips. A learned rover that follows the guide perfectly and
never waits does this; the holding heuristic team waits for the scouts' map first::

    python tools/guide_follower.py --config team_approach --eval-seed 18 --episodes 30
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from lsrc_env.config import merge_overrides
from lsrc_env.missions.config import load_mission
from lsrc_env.training.seeds import Split, episode_seeds
from lsrc_env.training.team_eval import learned_episode


class GuideFollower:
    """``act(observations)``: rovers copy ``guide_ux, guide_uy``; scouts stand (the episode
    replaces their actions with the boustrophedon's)."""

    def __init__(self, env_cfg) -> None:
        from lsrc_env import scout_rover_v0

        self.env = scout_rover_v0.parallel_env(env_cfg)
        lay = self.env.observation_layout(self.env.possible_agents[-1])
        if "guide_ux" not in lay.names:
            raise SystemExit("the config's rovers have no guide_ux, guide_uy: it needs "
                             "observation.rover_guide and observation.rover_approach_m")
        self.ux, self.uy = lay["guide_ux"].start, lay["guide_uy"].start

    def act(self, observations: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {a: (o[[self.ux, self.uy]].astype(np.float32) if a.startswith("rover")
                    else np.zeros(2, np.float32)) for a, o in observations.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="team_approach")
    ap.add_argument("--eval-seed", type=int, default=18)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--max-cycles", type=int, default=1000)
    args = ap.parse_args(argv)
    env_cfg, mission = load_mission(args.config)
    env_cfg = merge_overrides(env_cfg, {"limits": {"max_cycles": args.max_cycles},
                                        "science": {"goal_assignment": "allocated"}})
    policy = GuideFollower(env_cfg)
    rows = [learned_episode(env_cfg, policy, s, "guide_follower", "allocated",
                            scouts="boustrophedon", mission=mission)
            for s in episode_seeds(Split.TEST, args.episodes, run_seed=args.eval_seed)]
    t, total = sum(r.targets_reached for r in rows), sum(r.targets_total for r in rows)
    stuck, rovers = sum(r.immobilised for r in rows), sum(r.rovers for r in rows)
    print(f"guide follower behind boustrophedon scouts, {args.config}, test stream "
          f"{args.eval_seed}, {len(rows)} fields: targets {t}/{total} ({t / total:.3f}), "
          f"immobilised {stuck}/{rovers} ({stuck / rovers:.3f}), mean time "
          f"{np.mean([r.time_s for r in rows]):.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
