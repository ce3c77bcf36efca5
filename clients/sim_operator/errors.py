"""Errors of the simulated operators. Rooted in the client library's root, so a caller of
``tandem operator --sim`` catches one :class:`clients.session.errors.ClientError` for everything."""

from clients.session.errors import ClientError


class SimOperatorError(ClientError):
    """Bad configuration or input for a simulated operator (unknown skill, bad rotation...)."""


class EpisodeRunError(SimOperatorError):
    """An episode could not *run* (as opposed to the task failing): no episode start, no state."""
