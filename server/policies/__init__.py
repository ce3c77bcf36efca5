"""Policy versions end to end: register trained checkpoints, resolve what a session runs.

- `versions`: upload a checkpoint to the object store and register it (``kind@N``); the shipped
  checkpoints are the fallback "version 0", labelled ``kind@shipped+<sha256[:8]>``.
- `resolver`: at session creation, the latest version of each policy a mode needs, fetched
  into a local cache once per object key, checked readable, with its label.
"""

from server.policies.resolver import PolicyResolver, ResolvedPolicy, SessionPolicies
from server.policies.versions import (
    SHIPPED,
    checkpoint_key,
    register_checkpoint,
    shipped_label,
)

__all__ = [
    "SHIPPED",
    "PolicyResolver",
    "ResolvedPolicy",
    "SessionPolicies",
    "checkpoint_key",
    "register_checkpoint",
    "shipped_label",
]
