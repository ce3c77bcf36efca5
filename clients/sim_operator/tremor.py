"""Physiological tremor: the small involuntary 8-12 Hz oscillation of a human hand.

Physiological tremor of an outstretched hand has its spectral peak between 8 and 12 Hz and a
displacement of a fraction of a millimetre (healthy, rested) to a millimetre or two (fatigued,
novice gripping hard). We model it as a sum of sinusoids per axis whose frequencies are drawn in
the band and whose phases are random: band-limited, zero-mean, reproducible per seed, and
evaluable at any time (the operator samples it at its own streaming rate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError

TREMOR_BAND_HZ: tuple[float, float] = (8.0, 12.0)


@dataclass(frozen=True)
class TremorSpec:
    rms_m: float = 0.0005
    """Per-axis RMS displacement of the hand, metres."""
    rms_rad: float = 0.002
    """Per-axis RMS rotation of the hand, radians (a tenth of a degree)."""
    band_hz: tuple[float, float] = TREMOR_BAND_HZ
    components: int = 6
    """Sinusoids per axis: enough to look broadband within the band, few enough to be cheap."""


class PhysiologicalTremor:
    """Tremor offsets (translation in metres, rotation vector in radians) as functions of time."""

    def __init__(self, spec: TremorSpec, rng: np.random.Generator) -> None:
        low, high = spec.band_hz
        if not (0 < low < high) or spec.components < 1 or spec.rms_m < 0 or spec.rms_rad < 0:
            raise SimOperatorError(f"bad tremor spec {spec}")
        self.spec = spec
        shape = (6, spec.components)  # 3 translation axes + 3 rotation axes
        self._freq = rng.uniform(low, high, size=shape)
        self._phase = rng.uniform(0.0, 2.0 * math.pi, size=shape)
        # A sinusoid of amplitude a has RMS a/sqrt(2); K of them with random phases add in power.
        unit = math.sqrt(2.0 / spec.components)
        self._amplitude = np.empty(shape)
        self._amplitude[:3] = spec.rms_m * unit
        self._amplitude[3:] = spec.rms_rad * unit

    def _sample(self, t: float | np.ndarray) -> np.ndarray:
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        angles = 2.0 * math.pi * self._freq[None] * times[:, None, None] + self._phase[None]
        return (self._amplitude[None] * np.sin(angles)).sum(axis=2)  # (T, 6)

    def translation(self, t: float | np.ndarray) -> np.ndarray:
        """(3,) for a scalar ``t``, (T, 3) for an array of times."""
        out = self._sample(t)[:, :3]
        return out[0] if np.ndim(t) == 0 else out

    def rotation_vector(self, t: float | np.ndarray) -> np.ndarray:
        out = self._sample(t)[:, 3:]
        return out[0] if np.ndim(t) == 0 else out
