"""The closed set of errors the codec raises. Nothing else escapes ``protocol.decode``."""


class ProtocolError(Exception):
    """Root of every protocol error. ``code`` is the machine-readable name sent in error
    messages."""

    code: str = "protocol_error"


class DecodeError(ProtocolError):
    """The bytes are not a well-formed message (bad JSON, truncated binary frame, wrong magic)."""

    code = "malformed"


class UnknownMessageType(ProtocolError):
    """Well-formed, but the ``type`` is not one this protocol version defines."""

    code = "unknown_type"


class ValidationFailed(ProtocolError):
    """Well-formed and typed, but a field is missing, out of range or non-finite."""

    code = "invalid"


class MessageTooLarge(ProtocolError):
    """The frame exceeds ``Limits.max_message_bytes``."""

    code = "too_large"
