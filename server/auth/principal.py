"""Who is calling: the principal an API key stands for, and what its role lets it see.

An operator key acts as the operator its name names: its sessions are the sessions of that
operator (whoever created them), and so are their episodes and the operator's calibrations. A
trainer and an admin see everything. The role groups below are the only places a route's
policy is spelled (docs/security.md has the table of every route).
"""

from __future__ import annotations

from dataclasses import dataclass

from protocol.vocabulary import Role

EVERY_ROLE: frozenset[Role] = frozenset(Role)
DRIVING_ROLES: frozenset[Role] = frozenset({Role.OPERATOR, Role.ADMIN})
"""Who may create sessions, drive them and write calibrations (a trainer reads only)."""
ADMIN_ROLES: frozenset[Role] = frozenset({Role.ADMIN})
TRAINING_ROLES: frozenset[Role] = frozenset({Role.TRAINER, Role.ADMIN})
"""Who may promote, pin and roll back policy versions and schedule, request and cancel
retraining jobs: trainers and admins."""
READING_ROLES: frozenset[Role] = frozenset({Role.TRAINER, Role.ADMIN})
"""Who may read across operators (statistics, operators, devices, policies, datasets, live
sessions) and review episodes (tags, notes, spans): trainers and admins."""


@dataclass(frozen=True)
class Principal:
    key_id: str
    name: str
    role: Role

    @property
    def sees_everything(self) -> bool:
        """Every session, episode and calibration, whoever's (trainers and admins)."""
        return self.role != Role.OPERATOR

    def owns(self, operator: str | None) -> bool:
        """Whether this principal may see what belongs to the operator of this name."""
        return self.sees_everything or (operator is not None and operator == self.name)

    def may_list(self, operator: str | None) -> bool:
        """Whether a listing filtered by this operator name can show this principal anything
        (an operator key asking for another operator's sessions sees none)."""
        return self.owns(operator) or operator is None

    def listing_operator(self, operator: str | None) -> str | None:
        """The operator filter a listing runs with: the one asked for, or an operator key's own
        name (it sees only its own)."""
        return operator if self.sees_everything else self.name
