"""What the worker fork server imports once, so that every session worker shares it.

A worker imports torch, SAPIEN, ManiSkill, Pinocchio and the policies: ~300 MB of heap per
process when each worker imports them anew (the ``spawn`` start method). With ``forkserver``
(`server.worker.handle`), one process imports this module once and forks every worker from it;
the pages those imports filled stay shared, copy-on-write, until a worker writes to them.

Nothing here may start a thread, open a device or build a scene: a fork copies only the forking
thread, and a Vulkan or PhysX context must belong to the process that made it. Importing is
safe; the worker builds its own workcell after the fork (`server.worker.main`).

`gc.freeze()` moves everything imported into the collector's permanent generation: a collection
in a worker would otherwise touch (and so copy) every shared object's header.
"""

from __future__ import annotations

import gc

import gymnasium  # noqa: F401
import mani_skill.envs  # noqa: F401
import pinocchio  # noqa: F401
import sapien  # noqa: F401
import torch  # noqa: F401

import server.worker.build  # noqa: F401 - the modes, their policies and the recorder
import server.worker.main  # noqa: F401
import server.worker.teleop  # noqa: F401
import sim.workcell  # noqa: F401

gc.collect()
gc.freeze()
