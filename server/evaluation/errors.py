"""The evaluation harness's one exception root."""

from server.errors import ServerError


class EvaluationError(ServerError):
    """Bad configuration of an evaluation, or a run that could not produce a result."""
