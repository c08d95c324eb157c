"""The unplanned pelvis motion: seeded, band-limited, the stated RMS, consistent derivatives."""

import numpy as np
import pytest

from srl_planner.core.errors import InputError
from srl_planner.mpc import RandomPelvisMotion


def test_seeded_and_reproducible():
    a = RandomPelvisMotion(seed=7).sample(2.0)
    b = RandomPelvisMotion(seed=7).sample(2.0)
    c = RandomPelvisMotion(seed=8).sample(2.0)
    assert np.array_equal(a.offset_m, b.offset_m)
    assert not np.allclose(a.offset_m, c.offset_m)


def test_rms_over_many_seeds_is_the_stated_one():
    rms = np.array(
        [
            np.sqrt(np.mean(RandomPelvisMotion(seed=s).sample(20.0, from_zero=False).offset_m ** 2, axis=0))
            for s in range(20)
        ]
    )
    assert np.mean(rms, axis=0) == pytest.approx([0.005, 0.002], rel=0.1)


def test_velocity_and_acceleration_are_the_derivatives():
    s = RandomPelvisMotion(seed=1).sample(3.0)
    inner = slice(5, -5)
    velocity = np.gradient(s.offset_m, s.t_s, axis=0)
    acceleration = np.gradient(s.velocity_m_s, s.t_s, axis=0)
    assert np.allclose(velocity[inner], s.velocity_m_s[inner], atol=1e-3 * np.abs(s.velocity_m_s).max())
    assert np.allclose(acceleration[inner], s.acceleration_m_s2[inner], atol=1e-3 * np.abs(s.acceleration_m_s2).max())


def test_power_lies_in_the_band():
    s = RandomPelvisMotion(seed=2).sample(60.0, from_zero=False)
    x = s.offset_m[:, 0] - s.offset_m[:, 0].mean()
    power = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(x.size, s.t_s[1] - s.t_s[0])
    in_band = (f >= 0.08) & (f <= 2.5)
    assert power[in_band].sum() > 0.97 * power.sum()


def test_starts_from_zero_and_samples_between_ticks():
    s = RandomPelvisMotion(seed=3).sample(1.0, t0_s=2.0)
    assert np.allclose(s.offset_m[0], 0.0)
    offset, velocity, _ = s.at(2.0 + 0.5 / 1500.0)
    assert np.allclose(offset, 0.5 * (s.offset_m[0] + s.offset_m[1]))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rms_m": (0.1, 0.0)}, "random_rms_m"),
        ({"band_Hz": (2.0, 1.0)}, "band_Hz"),
        ({"seed": -1}, "random_seed"),
        ({"order": 0}, "order"),
    ],
)
def test_bad_parameters_are_named(kwargs, match):
    with pytest.raises(InputError, match=match):
        RandomPelvisMotion(**kwargs)
