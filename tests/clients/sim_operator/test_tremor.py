"""Physiological tremor: its power lies in 8-12 Hz and its amplitude is the one asked for."""

import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.tremor import PhysiologicalTremor, TremorSpec


def _band_fraction(signal: np.ndarray, rate_hz: float, band: tuple[float, float]) -> float:
    spectrum = np.abs(np.fft.rfft(signal - signal.mean())) ** 2
    freqs = np.fft.rfftfreq(len(signal), 1.0 / rate_hz)
    in_band = (freqs >= band[0]) & (freqs <= band[1])
    return float(spectrum[in_band].sum() / spectrum.sum())


@pytest.mark.parametrize("rate_hz", [30.0, 90.0, 250.0])
def test_power_is_in_the_physiological_band(rate_hz: float) -> None:
    tremor = PhysiologicalTremor(TremorSpec(rms_m=0.0005), np.random.default_rng(3))
    t = np.arange(0.0, 20.0, 1.0 / rate_hz)
    translation = tremor.translation(t)
    for axis in range(3):
        # Leakage from the finite window is the only power outside the band.
        assert _band_fraction(translation[:, axis], rate_hz, (7.5, 12.5)) > 0.95
    rotation = tremor.rotation_vector(t)
    assert _band_fraction(rotation[:, 0], rate_hz, (7.5, 12.5)) > 0.95


def test_spectral_peak_is_between_8_and_12_hz() -> None:
    tremor = PhysiologicalTremor(TremorSpec(), np.random.default_rng(11))
    rate = 200.0
    t = np.arange(0.0, 30.0, 1.0 / rate)
    signal = tremor.translation(t)[:, 1]
    spectrum = np.abs(np.fft.rfft(signal)) ** 2
    peak = np.fft.rfftfreq(len(signal), 1.0 / rate)[spectrum.argmax()]
    assert 8.0 <= peak <= 12.0


@pytest.mark.parametrize("rms", [0.0002, 0.001])
def test_amplitude_is_sub_millimetre_to_millimetre(rms: float) -> None:
    tremor = PhysiologicalTremor(TremorSpec(rms_m=rms), np.random.default_rng(5))
    t = np.arange(0.0, 60.0, 1.0 / 100.0)
    measured = np.sqrt((tremor.translation(t) ** 2).mean(axis=0))
    assert np.allclose(measured, rms, rtol=0.25)
    assert np.abs(tremor.translation(t)).max() < 6 * rms


def test_reproducible_per_seed_and_scalar_time() -> None:
    a = PhysiologicalTremor(TremorSpec(), np.random.default_rng(1))
    b = PhysiologicalTremor(TremorSpec(), np.random.default_rng(1))
    c = PhysiologicalTremor(TremorSpec(), np.random.default_rng(2))
    assert np.allclose(a.translation(1.234), b.translation(1.234))
    assert not np.allclose(a.translation(1.234), c.translation(1.234))
    assert a.translation(0.5).shape == (3,)
    assert np.allclose(a.translation(np.array([0.5]))[0], a.translation(0.5))


def test_bad_spec_is_refused() -> None:
    with pytest.raises(SimOperatorError):
        PhysiologicalTremor(TremorSpec(band_hz=(12.0, 8.0)), np.random.default_rng(0))
    with pytest.raises(SimOperatorError):
        PhysiologicalTremor(TremorSpec(rms_m=-1.0), np.random.default_rng(0))
