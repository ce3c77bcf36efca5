"""The parametric force controller (DexGrasp Copilot's eq. 1), one closing joint per finger.

While it grips, every finger's closing joint is commanded a little past where it is:

    q_c = q_m + dq,   dq = c * exp(-k * f)

with q_m the joint's measured angle and f the net contact force on that finger's tip (N). In
free air (f = 0) the finger is pushed `c` rad ahead of itself every step and closes at a steady
rate; as the fingertip presses on the object the increment decays, so the finger stops and the
grip settles where the drive's push, which grows with the increment, balances the contact force.
`c` sets how fast the hand closes, `k` how hard it grips. The joints that close no finger (the
Ability thumb's rotator) keep the target they had at the trigger.

One departure from a single `c` for every finger: the thumb's increment is `thumb_scale` times
the fingers'. The Ability hand grasps with its thumb already opposed, standing like a post the
fingers press the object against; flexing it as fast as the fingers curls it into the palm
before the object reaches it (measured: the object then hangs on one fingertip and drops on
the lift).

The defaults were chosen by measurement on train objects and seeds only (docs/benchmarks.md,
"Hand policy: the tactile test", which lists every setting tried): the tactile trial over
the 21 train objects x 2 seeds (1000-1041) for settings of c from 0.05 to 0.2 rad, k from 0 to
0.1 /N and the thumb's share from 0.3 to 1, taking the one that kept the most objects through
the shake (28/42), ties to the one that held more after the still hold. Those trials bring the
hand to the scripted grasp pose, its thumb already a post; `CAGE_GRIP` holds the constants for
the operators' top cage grip, which comes down with an unflexed thumb. With the hand's stiff
drives (1000 N·m/rad, 6 N·m limit) the push saturates whenever the increment exceeds 6 mrad,
so k sets the force at which a finger eases off: about 140 N of tip force at k = 0.02. Without
the force term (k = 0) the fingers that touch first shove light objects out of the hand
(12/42); a larger k lets them go slack (17/42 at k = 0.1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from policies.errors import PolicyConfigError
from policies.hand.phases import PhaseConfig, PhasedHandPolicy
from sim.hand_sensing import HandSensing


@dataclass(frozen=True)
class ForceControllerConfig:
    """Eq. 1's constants and the phase settings."""

    c: float = 0.1  # rad: the increment in free air (position scale)
    k: float = 0.02  # 1/N: how fast the increment decays with fingertip force (force gain)
    thumb_scale: float = 0.3  # the thumb's c as a share of the fingers'
    phases: PhaseConfig = field(default_factory=PhaseConfig)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.c) and self.c > 0 and np.isfinite(self.k) and self.k >= 0
                and 0 <= self.thumb_scale <= 1):
            raise PolicyConfigError(f"need c > 0, k >= 0 and thumb_scale in [0, 1], got "
                                    f"c={self.c}, k={self.k}, thumb_scale={self.thumb_scale}")


CAGE_GRIP = ForceControllerConfig(k=0.05, thumb_scale=1.0)
"""The constants for a hand that comes down on the object with the thumb opposed but not
flexed and the fingers straight (the top cage grip, a copilot session's open posture,
`sim.scripted.grasps.ability_cage_preshape`): there the thumb has as far to go as the fingers,
so it closes as fast (thumb_scale 1), and the fingers ease off at a lower force (k = 0.05 /N,
about 55 N at the drives' limit) so they cage the object instead of flicking it out of the
open hand. Chosen from the operators' grip on train objects and seeds only: from the simulated
operator's aim (`tandem eval hand-tactile --approach operator --split train --seed 1000
--trials 42`) it held 30 of 42 after the lift against the defaults' 25 (docs/benchmarks.md,
"Copilot vs teleop"; the finer grid it was picked from is in docs/benchmarks-history.md)."""


class ForceController(PhasedHandPolicy):
    """Eq. 1 on every finger, inside the shared grasp phases."""

    def __init__(self, robot: str = "xarm7_ability",
                 config: ForceControllerConfig | None = None) -> None:
        self.config = config or ForceControllerConfig()
        super().__init__(robot, self.config.phases)
        self._base = np.asarray(self.spec.rest_hand_q, dtype=np.float64)
        self._scale = np.array([self.config.thumb_scale if f == "thumb" else 1.0
                                for f in self.hand.fingers])

    @property
    def name(self) -> str:
        """``force-controller``."""
        return "force-controller"

    @property
    def version(self) -> str:
        """The constants it runs with."""
        c = self.config
        return f"force-controller(c={c.c:g},k={c.k:g},thumb={c.thumb_scale:g})"

    def increments(self, tip_forces: np.ndarray) -> np.ndarray:
        """(F,) eq. 1's dq per finger for fingertip forces `tip_forces` (N)."""
        forces = np.maximum(np.asarray(tip_forces, dtype=np.float64), 0.0)
        return self.config.c * self._scale * np.exp(-self.config.k * forces)

    def _start_grip(self, sensing: HandSensing, targets: np.ndarray) -> None:
        self._base = targets  # the non-closing joints stay where they were commanded

    def _grip(self, sensing: HandSensing) -> np.ndarray:
        targets = self._base.copy()
        targets[self._closing] = sensing.q[self._closing] + self.increments(sensing.tip_forces)
        return targets
