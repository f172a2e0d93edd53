"""Known answers for the simulator's thermal noise (radarlab.sim.ifsim.standard_complex_normal,
thermal_noise): circular complex Gaussian, E|z|^2 = 2 before scaling, I and Q independent
standard normals. Statistical checks are at >= 4 standard errors of a seeded draw."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.sim.host import Host
from radarlab.sim.ifsim import standard_complex_normal, thermal_noise
from radarlab.waveform import RADAR_A

N = 1_000_000


@pytest.fixture(scope="module")
def z() -> np.ndarray:
    return standard_complex_normal(np.random.default_rng(11), np.empty(N, np.complex64))


def test_power_and_moments_are_those_of_two_independent_standard_normals(z):
    power = np.abs(z.astype(np.complex128)) ** 2
    # |z|^2 is exponential with mean 2 (SD 2): SE 2 / sqrt(N)
    assert abs(power.mean() - 2.0) < 4 * 2.0 / np.sqrt(N)
    for part in (z.real.astype(float), z.imag.astype(float)):
        assert abs(part.mean()) < 4 / np.sqrt(N)
        assert abs(part.var() - 1.0) < 4 * np.sqrt(2.0 / N)
        kurt = np.mean(part**4) / np.mean(part**2) ** 2
        assert abs(kurt - 3.0) < 4 * np.sqrt(24.0 / N)
    corr = np.mean(z.real.astype(float) * z.imag.astype(float))
    assert abs(corr) < 4 / np.sqrt(N)


@pytest.mark.parametrize("x", [0.5, 2.0, 4.5, 8.0])
def test_tail_of_the_power_is_exponential(z, x):
    """P(|z|^2 / 2 > x) = exp(-x) for a circular Gaussian (chi-square with 2 degrees)."""
    p = np.exp(-x)
    frac = np.mean(np.abs(z.astype(np.complex128)) ** 2 / 2.0 > x)
    assert abs(frac - p) < 4 * np.sqrt(p * (1 - p) / N)


def test_phase_is_uniform(z):
    """Counts in 16 phase sectors: each 1/16 within 4 binomial SE."""
    phase = np.angle(z.astype(np.complex128))
    counts, _ = np.histogram(phase, bins=16, range=(-np.pi, np.pi))
    p = 1 / 16
    assert np.all(np.abs(counts / N - p) < 4 * np.sqrt(p * (1 - p) / N))


class _FixedUniforms:
    """A stand-in generator: ``random`` returns the given float64 and float32 uniforms."""

    def __init__(self, u: np.ndarray, v: np.ndarray):
        self.u, self.v = u, v

    def random(self, n, dtype=np.float64):
        return (self.u if dtype == np.float64 else self.v)[:n].astype(dtype)


def test_magnitude_and_phase_by_hand():
    """u -> |z| = sqrt(-2 ln(1 - u)), v -> arg z = 2 pi v; the magnitude comes from a float64
    uniform, so that u = 1 - 2^-50 gives sqrt(100 ln 2) = 8.33 (a float32 uniform would stop
    at 5.77)."""
    u = np.array([0.0, 0.5, 1.0 - 2.0**-50, 1.0 - np.exp(-2.0)])
    v = np.array([0.0, 0.25, 0.5, 0.125], dtype=np.float32)
    out = standard_complex_normal(_FixedUniforms(u, v), np.empty(4, np.complex64))
    mag = np.sqrt(-2 * np.log1p(-u))
    want = mag * np.exp(2j * np.pi * v.astype(float))
    np.testing.assert_allclose(out, want, atol=2e-6 * max(1.0, mag.max()))
    assert abs(out[2]) == pytest.approx(np.sqrt(100 * np.log(2)), rel=1e-6)
    assert abs(out[0]) == 0.0


def test_thermal_noise_power_layout_and_seed():
    host = Host(RADAR_A.replace(n_chirps=64))
    a = thermal_noise(host, np.random.default_rng(5))
    b = thermal_noise(host, np.random.default_rng(5))
    c = thermal_noise(host, np.random.default_rng(6))
    w = host.waveform
    assert a.shape == (w.n_chirps, w.n_rx, w.n_samples) and a.dtype == np.complex64
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    n = a.size
    mean_power = np.mean(np.abs(a.astype(np.complex128)) ** 2)
    assert abs(mean_power / host.noise_power_w - 1.0) < 4 / np.sqrt(n)
