"""Data-parallel training under torchrun: which process this is, its device, its share.

`torchrun --nproc_per_node N ...` starts N processes with ``RANK``, ``WORLD_SIZE``,
``LOCAL_RANK`` and the rendezvous in their environment; `from_environment` joins them into one
process group: **NCCL on CUDA** when this process sees a GPU (each process takes the GPU of its
local rank), **gloo on the CPU** otherwise. The model is wrapped in `DistributedDataParallel`
(its gradients averaged over the processes at every step, so every process applies the same
update to the same weights), and each global batch is split across the processes
(`Parallel.shard`): a run on N processes takes as many optimiser steps on global batches of the
same size as one process would, each process computing 1/N of every batch (the batches'
order and noise differ from a one-process run's, so the weights do too). Without
``WORLD_SIZE`` (or with 1) it is one process and nothing is wrapped.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn


@dataclass(frozen=True)
class Parallel:
    """This process's place among the training processes."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    backend: str = "none"  # "gloo", "nccl", or "none" for one process
    device: str = "cpu"

    @property
    def is_main(self) -> bool:
        """Rank 0: the process that writes, registers and prints."""
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    def wrap(self, model: nn.Module, unused_parameters: bool = False) -> nn.Module:
        """`model` (already on `device`) under DDP when there are several processes.
        `unused_parameters`: some parameters get no gradient (a head whose loss term is
        switched off), which DDP must then look for at every step."""
        if not self.distributed:
            return model
        from torch.nn.parallel import DistributedDataParallel

        ids = [self.local_rank] if self.device.startswith("cuda") else None
        return DistributedDataParallel(model, device_ids=ids,
                                       find_unused_parameters=unused_parameters)

    def shard(self, batch: np.ndarray) -> np.ndarray:
        """This process's part of a global batch: every world_size-th index from its rank, the
        batch first padded by repeating its head to a multiple of world_size, so every process
        has a non-empty batch of one size (their gradients are averaged as equals)."""
        if not self.distributed:
            return batch
        short = (-len(batch)) % self.world_size
        padded = np.concatenate([batch, np.resize(batch, short)]) if short else batch
        return padded[self.rank :: self.world_size]

    def gather(self, value: Any) -> list[Any]:
        """`value` from every process, in rank order (a collective: every rank must call it)."""
        if not self.distributed:
            return [value]
        import torch.distributed as dist

        out: list[Any] = [None] * self.world_size
        dist.all_gather_object(out, value)
        return out


def from_environment() -> Parallel:
    """This process's `Parallel` from torchrun's environment, the process group initialised;
    one process (`Parallel()` on the CPU, or on the GPU when there is one) without it."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    cuda = torch.cuda.is_available()
    if world <= 1:
        return Parallel(device="cuda:0" if cuda else "cpu")
    import torch.distributed as dist

    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    backend = "nccl" if cuda else "gloo"
    device = f"cuda:{local}" if cuda else "cpu"
    if cuda:
        torch.cuda.set_device(local)
    if not dist.is_initialized():
        dist.init_process_group(backend=backend)
    return Parallel(rank, world, local, backend, device)


def shutdown(parallel: Parallel) -> None:
    """Leave the process group (after the last collective)."""
    if parallel.distributed:
        import torch.distributed as dist

        if dist.is_initialized():
            dist.destroy_process_group()


def parameter_digest(model: nn.Module) -> str:
    """SHA-256 of the model's parameters and buffers (names, shapes, bytes): equal on every
    process exactly when their weights are bit-for-bit the same."""
    digest = hashlib.sha256()
    for name, tensor in sorted(model.state_dict().items()):
        digest.update(name.encode())
        digest.update(str(tuple(tensor.shape)).encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return digest.hexdigest()


def agree(digests: Sequence[str]) -> bool:
    """Whether every process ended with the same weights."""
    return len(set(digests)) == 1
