"""Net contact force on each fingertip, from the simulator's contacts: the hand's sense of touch.

PhysX reports, after each physics step, every touching pair of bodies with its contact points
and each point's impulse (N·s) over that step, applied to the pair's first body. The net force
on a fingertip is the sum of the impulses of every point on it, each signed by which side of the
pair the fingertip is, divided by the physics timestep. This is how ManiSkill computes
``Articulation.get_net_contact_forces`` on the CPU backend; we do it in one pass over the
contacts for all fingertips at once, and check the result instead of trusting it.

The contacts are those of the *last* physics substep of a control step (PhysX keeps only the
latest), so the force is the one acting at the end of the step, not an average over it.

A glitch (a NaN impulse, or an impulse far beyond what the scene can produce) never raises: the
reading comes back marked invalid, with the reason, so a hand policy can hold its last command
and the step record can say why. `MAX_PLAUSIBLE_FORCE_N` is the limit.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

MAX_PLAUSIBLE_FORCE_N = 1000.0
"""Above this a fingertip reading is a simulator glitch, not a force. A finger drive gives at most
6 N·m, under 300 N at the tip; the arm pressing a fingertip into the table stays below that too
(measured: under 100 N when the scripted grasps push into the table). A penetration the solver
resolves in one step can report tens of kN, and those are what this limit rejects."""


class _ContactPoint(Protocol):
    @property
    def impulse(self) -> Any: ...


class _Body(Protocol):
    @property
    def entity(self) -> object: ...


class _Contact(Protocol):
    @property
    def bodies(self) -> Sequence[_Body]: ...

    @property
    def points(self) -> Sequence[_ContactPoint]: ...


@dataclass(frozen=True)
class FingertipForces:
    """One reading of the net contact force on each fingertip (robot order of fingers)."""

    links: tuple[str, ...]
    vectors: np.ndarray  # (F, 3) N, world frame, the force *on* each fingertip
    valid: bool  # False: a glitch; `vectors` are then zero and must not be used
    reason: str | None = None  # why the reading is invalid

    @property
    def magnitudes(self) -> np.ndarray:
        """(F,) N: the size of each fingertip's net force."""
        return np.linalg.norm(self.vectors, axis=1)

    @classmethod
    def invalid(cls, links: Sequence[str], reason: str) -> FingertipForces:
        """A reading that failed, with zero vectors."""
        return cls(tuple(links), np.zeros((len(links), 3)), False, reason)


def net_fingertip_forces(
    contacts: Iterable[_Contact],
    tip_entities: Sequence[object],
    links: Sequence[str],
    timestep: float,
    limit: float = MAX_PLAUSIBLE_FORCE_N,
) -> FingertipForces:
    """The net force on each body in `tip_entities` (named `links`) from PhysX `contacts`.

    Pure: it needs only objects shaped like PhysX's contacts, so glitches can be tested."""
    if len(tip_entities) != len(links):
        raise ValueError(f"{len(tip_entities)} tip bodies for {len(links)} links")
    if not timestep > 0:
        return FingertipForces.invalid(links, f"physics timestep {timestep} is not positive")
    index = {id(entity): i for i, entity in enumerate(tip_entities)}
    impulses = np.zeros((len(links), 3))
    for contact in contacts:
        first, second = (index.get(id(body.entity)) for body in contact.bodies[:2])
        if first is None and second is None:
            continue
        total = np.zeros(3)
        for point in contact.points:
            total += np.asarray(point.impulse, dtype=np.float64)
        # The impulse acts on the first body; the second gets its opposite.
        if first is not None:
            impulses[first] += total
        if second is not None:
            impulses[second] -= total
    vectors = impulses / timestep
    if not np.all(np.isfinite(vectors)):
        bad = [links[int(i)] for i in np.flatnonzero(~np.isfinite(vectors).all(axis=1))]
        return FingertipForces.invalid(links, f"non-finite contact force on {', '.join(bad)}")
    magnitudes = np.linalg.norm(vectors, axis=1)
    if magnitudes.max(initial=0.0) > limit:
        worst = int(np.argmax(magnitudes))
        return FingertipForces.invalid(
            links, f"contact force {magnitudes[worst]:.3g} N on {links[worst]} is above the "
                   f"{limit:g} N plausible limit")
    return FingertipForces(tuple(links), vectors, True)


def read_fingertip_forces(env: Any, links: Sequence[str],
                          limit: float = MAX_PLAUSIBLE_FORCE_N) -> FingertipForces:
    """The fingertip forces in a ManiSkill env (CPU physics) after its latest step.

    `env` is the unwrapped env (`Workcell.env`); `links` are link names of its robot
    (`sim.robots.fingertips`)."""
    robot = env.agent.robot
    try:
        entities = [robot.links_map[name]._objs[0].entity for name in links]
    except KeyError as exc:
        raise ValueError(f"robot {robot.name} has no link {exc}") from exc
    try:
        contacts = env.scene.px.get_contacts()
    except RuntimeError as exc:  # a broken physics scene: a reading that failed, not a crash
        return FingertipForces.invalid(links, f"contacts unavailable: {exc}")
    return net_fingertip_forces(contacts, entities, links, float(env.scene.timestep), limit)
