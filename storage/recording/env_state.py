"""Flattening simulator state dicts for ``StepRecord.env_state``, and back.

ManiSkill's ``env.get_state_dict()`` is nested (``{"actors": {"cube": (num_envs, 13)},
"articulations": {"panda": (num_envs, 13 + 2 dof)}, "controller": {...}}``) and batched over
environments. A recording holds one environment, unbatched, under "/"-joined keys
(``"actors/cube"``), which is also how ManiSkill's ``.h5`` trajectories nest their groups.
Tensors are accepted through ``numpy.asarray`` (CPU tensors implement ``__array__``), so this
module needs no torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from storage.recording.errors import InvalidRecordError

SEPARATOR = "/"


def flatten_env_state(state: Mapping[str, Any], *, env_index: int | None = 0,
                      prefix: str = "") -> dict[str, np.ndarray]:
    """``{"a/b": array}`` of a nested state dict; ``env_index`` picks one env of a batch.

    ``env_index=None`` keeps arrays as they are (already unbatched).
    """
    flat: dict[str, np.ndarray] = {}
    for key, value in state.items():
        if not isinstance(key, str) or not key or SEPARATOR in key:
            raise InvalidRecordError(f"state keys must be non-empty and free of '/': {key!r}")
        path = f"{prefix}{SEPARATOR}{key}" if prefix else key
        if isinstance(value, Mapping):
            flat.update(flatten_env_state(value, env_index=env_index, prefix=path))
            continue
        array = np.asarray(value)
        if env_index is not None:
            if array.ndim == 0 or array.shape[0] <= env_index:
                raise InvalidRecordError(f"state {path} of shape {array.shape} has no env "
                                         f"{env_index}")
            array = array[env_index]
        flat[path] = np.array(array, copy=True)
    return flat


def unflatten_env_state(flat: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """Inverse of :func:`flatten_env_state` (unbatched arrays)."""
    nested: dict[str, Any] = {}
    for path, value in flat.items():
        parts = path.split(SEPARATOR)
        node = nested
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise InvalidRecordError(f"state key {path!r} collides with a leaf")
            node = child
        if parts[-1] in node:
            raise InvalidRecordError(f"state key {path!r} collides with a group")
        node[parts[-1]] = value
    return nested
