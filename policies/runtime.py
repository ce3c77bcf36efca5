"""Process-level settings for inference and training on a shared CPU."""

from __future__ import annotations

import torch

from policies.errors import PolicyConfigError


def limit_torch_threads(n: int = 1) -> None:
    """Use `n` intra-op threads. Session workers and the 2-core development box share CPUs with
    physics and other processes; torch's default (one thread per core) oversubscribes them and
    makes small-batch inference slower, not faster."""
    if n < 1:
        raise PolicyConfigError(f"thread count must be >= 1, got {n}")
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
