"""The root of every error raised by :mod:`policies`."""


class PolicyError(Exception):
    """Base class for policy loading, training and inference errors."""


class CheckpointError(PolicyError):
    """A checkpoint is missing, unreadable, or was trained for another model shape."""
