"""Protocol version negotiation.

The version is a single integer bumped on any incompatible change. A client names the version it
speaks in ``hello``; the server accepts any in ``SUPPORTED_VERSIONS`` and closes with
``CloseCode.UNSUPPORTED_VERSION`` otherwise.
"""

PROTOCOL_VERSION: int = 1
SUPPORTED_VERSIONS: frozenset[int] = frozenset({1})
