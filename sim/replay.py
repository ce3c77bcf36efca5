"""ManiSkill's own trajectory replay, with Tandem's tasks registered.

``python -m sim.replay ARGS`` is ``python -m mani_skill.trajectory.replay_trajectory ARGS``
(same arguments, same output) for the ``.h5`` files ``tandem export maniskill`` writes, e.g.::

    python -m sim.replay --traj-path episodes.h5 --use-env-states --save-traj --allow-failure

ManiSkill's tool alone stops at ``gym.make("TandemPickPlace-v1")`` with ``NameNotFound``: the
tasks register with gymnasium when ``sim.tasks`` is imported, and nothing in ManiSkill imports
it. This module imports it, then hands the arguments to ManiSkill's ``main``.
"""

from __future__ import annotations

import multiprocessing as mp
import sys
from collections.abc import Sequence

# At import, not in main(): with `-n N` ManiSkill replays in N spawned processes, which import
# this module (the parent's __main__) but do not run main(), and gym.make the task there.
import sim.tasks  # noqa: F401


def main(argv: Sequence[str] | None = None) -> None:
    """Run ManiSkill's replay on ``argv`` (default ``sys.argv[1:]``)."""
    from mani_skill.trajectory import replay_trajectory

    args = list(sys.argv[1:] if argv is None else argv)
    replay_trajectory.main(replay_trajectory.parse_args(args))


if __name__ == "__main__":
    # As ManiSkill's own entry point does (its -n N workers need spawn, not fork).
    mp.set_start_method("spawn")
    main()
