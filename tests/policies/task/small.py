"""A task-policy configuration small enough to train in a second or two."""

from __future__ import annotations

from policies.task.model import NetConfig
from policies.task.training import TaskTrainConfig

SMALL_NET = NetConfig(widths=(32, 32), point_widths=(8, 16), head_width=32, part_width=16,
                      members=2, chunk=3)
SMALL = TaskTrainConfig(epochs=15, batch_size=64, learning_rate=3e-3, n_points=16,
                        net=SMALL_NET)
