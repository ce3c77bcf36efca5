"""The root of every error raised by :mod:`policies`."""


class PolicyError(Exception):
    """Base class for policy loading, training and inference errors."""


class CheckpointError(PolicyError):
    """A checkpoint is missing, unreadable, or was trained for another model shape."""


class PolicyConfigError(PolicyError, ValueError):
    """A model, layer or training setting is out of range (a programming or config mistake)."""


class PolicyInputError(PolicyError, ValueError):
    """An observation handed to a policy has the wrong shape or non-finite values."""


class DatasetError(PolicyError):
    """Training data is missing, empty, or cannot be read into a training set."""


class NoFeasibleGraspError(PolicyError):
    """Every sampled grasp candidate was rejected as infeasible."""
