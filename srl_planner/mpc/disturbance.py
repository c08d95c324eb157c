"""Unplanned wearer motion: band-limited random motion of the pelvis (mount), seeded.

The planner knows the wearer's sway (a sinusoid in the task). A real wearer also moves
in ways nobody planned: shifting weight, breathing, bracing against the drill. This
generator models that as zero-mean Gaussian noise with the power spectrum of white
noise through a Butterworth band-pass filter applied forward and backward (the
magnitude ``|H(f)|²`` that ``scipy.signal.sosfiltfilt`` gives, zero phase), scaled to a
stated RMS, separately for the forward and the up component.

Assumptions (not from the paper; stated defaults):

* band 0.1-2 Hz: slower than the stance, faster than posture drift, the range of
  voluntary trunk and pelvis motion during standing work (postural sway has most of
  its power below 1 Hz);
* RMS 5 mm forward, 2 mm up (the forward component is the wall-normal disturbance; the
  planned sway of the panel task is 10 mm amplitude, 7 mm RMS);
* order-4 Butterworth band edges (order 8 after the forward-backward pass): steep enough
  that the acceleration spectrum (w^4 |H|^2) falls off above the band too.

The signal is synthesised in the frequency domain on a periodic grid (length a power
of two at least twice the run), so position, velocity and acceleration are exact
derivatives of one another (``i w`` and ``-w²`` times the same spectrum), sampled at
the grid's rate and interpolated linearly in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal

from ..core.errors import InputError

__all__ = ["RandomPelvisMotion", "PelvisMotionSamples"]

_SAMPLE_RATE_HZ = 1500.0  # the controller rate: the samples land on the loop's ticks


@dataclass(frozen=True)
class PelvisMotionSamples:
    """Samples of the motion on a uniform grid: t (n,) [s]; offset, velocity, acceleration (n, 2)."""

    t_s: np.ndarray
    offset_m: np.ndarray
    velocity_m_s: np.ndarray
    acceleration_m_s2: np.ndarray

    def at(self, t_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offset, velocity, acceleration) (2,) each at ``t_s`` [s], linear between samples."""
        t0, dt = self.t_s[0], self.t_s[1] - self.t_s[0]
        x = min(max((t_s - t0) / dt, 0.0), self.t_s.size - 1.000001)
        i = int(x)
        frac = x - i
        return tuple(
            a[i] + frac * (a[i + 1] - a[i]) for a in (self.offset_m, self.velocity_m_s, self.acceleration_m_s2)
        )

    def rows(self, t_s: np.ndarray) -> np.ndarray:
        """(..., 6) offset, velocity, acceleration (forward, up) at times ``t_s`` [s], linear between samples.

        The column order of the coupled simulation's environment rows (mount columns 0-5 of
        :data:`~srl_planner.simulation.plant.ENV_COLUMNS`); outside the sampled span the end values.
        """
        t = np.asarray(t_s, dtype=float)
        out = np.empty(t.shape + (6,))
        for c, a in enumerate((self.offset_m, self.velocity_m_s, self.acceleration_m_s2)):
            for j in range(2):
                out[..., 2 * c + j] = np.interp(t, self.t_s, a[:, j])
        return out


@dataclass(frozen=True)
class RandomPelvisMotion:
    """Band-limited random pelvis motion (module docstring).

    Attributes:
        rms_m: (forward, up) RMS displacement [m], each in [0, 0.05].
        band_Hz: (low, high) band edges [Hz], 0 < low < high <= 20.
        order: Butterworth order of each band edge, 1..8.
        seed: seed of ``numpy.random.default_rng``.
    """

    rms_m: tuple[float, float] = (0.005, 0.002)
    band_Hz: tuple[float, float] = (0.1, 2.0)
    order: int = 4
    seed: int = 0

    def __post_init__(self) -> None:
        rms = tuple(float(x) for x in self.rms_m)
        if len(rms) != 2 or not all(math.isfinite(x) and 0.0 <= x <= 0.05 for x in rms):
            raise InputError(f"wearer.random_rms_m = {self.rms_m!r} must be two RMS values in [0, 0.05] m")
        band = tuple(float(x) for x in self.band_Hz)
        if len(band) != 2 or not (math.isfinite(band[1]) and 0.0 < band[0] < band[1] <= 20.0):
            raise InputError(f"band_Hz = {self.band_Hz!r} must satisfy 0 < low < high <= 20 Hz")
        if isinstance(self.order, bool) or not isinstance(self.order, int) or not 1 <= self.order <= 8:
            raise InputError(f"order = {self.order!r} must be an integer in [1, 8]")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"wearer.random_seed = {self.seed!r} must be a non-negative integer")
        object.__setattr__(self, "rms_m", rms)
        object.__setattr__(self, "band_Hz", band)

    def power_gain(self, frequency_Hz: np.ndarray) -> np.ndarray:
        """``|H(f)|²`` of the band-pass applied forward and backward (unit peak)."""
        sos = signal.butter(self.order, self.band_Hz, btype="bandpass", fs=_SAMPLE_RATE_HZ, output="sos")
        _, h = signal.sosfreqz(sos, worN=np.asarray(frequency_Hz, dtype=float), fs=_SAMPLE_RATE_HZ)
        return np.abs(h) ** 2

    def sample(self, duration_s: float, t0_s: float = 0.0, *, from_zero: bool = True) -> PelvisMotionSamples:
        """The motion from ``t0_s`` over ``duration_s`` [s] at 1.5 kHz (module docstring).

        ``from_zero``: shift the offset so it starts at 0 (the run starts where the wearer
        stands then; velocity and acceleration are unchanged, the RMS about the start grows).
        """
        if not (math.isfinite(duration_s) and 0.0 < duration_s <= 600.0):
            raise InputError(f"duration_s = {duration_s!r} must be in (0, 600] s")
        rng = np.random.default_rng(self.seed)
        dt = 1.0 / _SAMPLE_RATE_HZ
        shortest = max(2.0 * duration_s, 4.0 / self.band_Hz[0])  # room for the lowest frequency to decorrelate
        n = 1 << int(math.ceil(math.log2(shortest / dt)))
        frequency = np.fft.rfftfreq(n, dt)
        gain = np.sqrt(self.power_gain(frequency))
        omega = 2.0 * math.pi * frequency
        count = int(math.floor(duration_s / dt + 1e-9)) + 1
        out = np.zeros((3, count, 2))
        for axis, rms in enumerate(self.rms_m):
            spectrum = np.fft.rfft(rng.standard_normal(n)) * gain
            offset = np.fft.irfft(spectrum, n)
            spread = float(np.sqrt(np.mean(offset**2)))
            scale = 0.0 if spread == 0.0 else rms / spread
            for order, factor in enumerate((1.0, 1j * omega, -(omega**2))):
                out[order, :, axis] = scale * np.fft.irfft(spectrum * factor, n)[:count]
        if from_zero:
            out[0] -= out[0, 0]
        t = t0_s + dt * np.arange(count)
        return PelvisMotionSamples(t_s=t, offset_m=out[0], velocity_m_s=out[1], acceleration_m_s2=out[2])
