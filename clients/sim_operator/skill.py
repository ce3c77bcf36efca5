"""Skill presets: how fast, how precise and how error-prone a simulated operator is.

The numbers are in the range reported for human reaching and teleoperation: visual reaction
times of 0.2-0.35 s, Fitts' slopes of 0.1-0.3 s/bit, tremor of a few tenths of a millimetre to a
millimetre, aim errors of millimetres (expert) to a centimetre or more (novice). Teleoperating a
robot through a clutch is slower than reaching with one's own arm, which the ``max_speed`` cap
and the settle tolerance express.
"""

from __future__ import annotations

from dataclasses import dataclass

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.tremor import TremorSpec


@dataclass(frozen=True)
class SkillPreset:
    name: str
    fitts_a_s: float
    """Fitts' law intercept (s)."""
    fitts_b_s: float
    """Fitts' law slope (s per bit)."""
    max_speed_mps: float
    """Peak hand speed the operator allows themselves while steering a robot."""
    reaction_delay_s: float
    """Visual feedback delay: the operator acts on what the robot looked like this long ago."""
    pause_s: tuple[float, float]
    """Hesitation between movements (uniform range)."""
    aim_error_m: float
    """Std of the horizontal aim error of a pre-grasp or a placement."""
    gross_miss_m: float
    """Size of a gross aim mistake (a grasp that misses the object and must be retried)."""
    mistake_rate: float
    """Probability that a grasp attempt is a gross miss."""
    settle_tolerance_m: float
    """How close the hand must look to its goal before the operator moves on."""
    settle_timeout_s: float
    """How long the operator keeps correcting before moving on anyway."""
    hand_close_s: float
    """Time to close (or open) the hand fully."""
    tremor: TremorSpec
    correction_gain: float
    """Rate (1/s) at which the operator corrects a residual the robot shows."""
    max_grasp_attempts: int

    def __post_init__(self) -> None:
        if not 0.0 <= self.mistake_rate < 1.0:
            raise SimOperatorError("mistake_rate must be in [0, 1)")
        if min(self.fitts_a_s, self.fitts_b_s, self.reaction_delay_s, self.aim_error_m) < 0:
            raise SimOperatorError("skill times and errors must be >= 0")
        if self.max_speed_mps <= 0 or self.hand_close_s <= 0 or self.max_grasp_attempts < 1:
            raise SimOperatorError("speed, hand closing time and attempts must be positive")


EXPERT = SkillPreset(
    name="expert",
    fitts_a_s=0.30,
    fitts_b_s=0.15,
    max_speed_mps=0.25,
    reaction_delay_s=0.20,
    pause_s=(0.05, 0.2),
    aim_error_m=0.003,
    gross_miss_m=0.05,
    mistake_rate=0.05,
    settle_tolerance_m=0.012,
    settle_timeout_s=1.5,
    hand_close_s=0.6,
    tremor=TremorSpec(rms_m=0.0003, rms_rad=0.0015),
    correction_gain=2.0,
    max_grasp_attempts=4,
)

NOVICE = SkillPreset(
    name="novice",
    fitts_a_s=0.45,
    fitts_b_s=0.30,
    max_speed_mps=0.15,
    reaction_delay_s=0.35,
    pause_s=(0.3, 0.8),
    aim_error_m=0.008,
    gross_miss_m=0.06,
    mistake_rate=0.25,
    settle_tolerance_m=0.018,
    settle_timeout_s=2.5,
    hand_close_s=0.9,
    tremor=TremorSpec(rms_m=0.0010, rms_rad=0.004),
    correction_gain=1.2,
    max_grasp_attempts=4,
)

SKILLS: dict[str, SkillPreset] = {preset.name: preset for preset in (EXPERT, NOVICE)}


def get_skill(name: str) -> SkillPreset:
    try:
        return SKILLS[name]
    except KeyError:
        raise SimOperatorError(f"unknown skill {name!r}; known: {', '.join(SKILLS)}") from None
