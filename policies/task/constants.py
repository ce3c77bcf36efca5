"""What the command line lists without importing torch or the simulator: the loss terms' names
and the seed ranges kept apart (demonstrations, tuning, report)."""

from __future__ import annotations

TERMS = ("l1", "l2", "direction", "closure", "aux_pose", "parts", "dagger")
"""The loss terms of `policies.task.losses`, in `LossConfig`'s order (``dagger`` is off unless
given a weight: it needs a dataset version's proposals)."""

RECORDED_SEEDS = (20000, 20029)
"""Seeds of the shipped checkpoint's recorded demonstrations (inclusive)."""
TUNING_SEEDS = (21000, 21049)
"""Seeds every choice of data size, network and loss was made on (`tandem eval policy`)."""
REPORT_SEEDS = (22000, 22059)
"""Seeds the benchmark reports on, used for nothing else."""
SIM_FIRST_SEED = 30000
"""First seed of scripted development demonstrations (`--data sim`)."""
