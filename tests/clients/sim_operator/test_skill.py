import dataclasses

import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.skill import EXPERT, NOVICE, get_skill


def test_novice_is_slower_less_precise_and_makes_more_mistakes() -> None:
    assert NOVICE.fitts_b_s > EXPERT.fitts_b_s and NOVICE.max_speed_mps < EXPERT.max_speed_mps
    assert NOVICE.reaction_delay_s > EXPERT.reaction_delay_s
    assert NOVICE.aim_error_m > EXPERT.aim_error_m
    assert NOVICE.tremor.rms_m > EXPERT.tremor.rms_m
    assert NOVICE.mistake_rate > EXPERT.mistake_rate
    # Physiological tremor: sub-millimetre to millimetre.
    assert 0.0001 <= EXPERT.tremor.rms_m < NOVICE.tremor.rms_m <= 0.002


def test_lookup_and_validation() -> None:
    assert get_skill("expert") is EXPERT
    with pytest.raises(SimOperatorError):
        get_skill("wizard")
    with pytest.raises(SimOperatorError):
        dataclasses.replace(EXPERT, mistake_rate=1.0)
    with pytest.raises(SimOperatorError):
        dataclasses.replace(EXPERT, max_speed_mps=0.0)
