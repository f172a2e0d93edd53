"""CFAR known answers: design P_fa on complex Gaussian noise, edges, the 6 dB noise-floor
rise (CA-CFAR stays at its design P_fa, a fixed threshold set on the clean floor does not),
and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.chain.cfar import (
    ca_cfar,
    cfar_threshold_factor,
    os_cfar,
    os_pfa,
    os_threshold_factor,
    training_variance_factor,
)
from radarlab.chain.fft import scaled_window
from radarlab.chain.peaks import group_peaks
from radarlab.chain.pipeline import map_cell_correlation
from radarlab.chain.threshold import calibrate_fixed_threshold, fixed_threshold
from radarlab.chain.windows import cell_power_correlation


def exp_power(rng: np.random.Generator, shape: tuple[int, ...], looks: int = 1) -> np.ndarray:
    """Square-law power of complex Gaussian noise (unit mean), averaged over ``looks`` channels."""
    return rng.gamma(looks, 1.0 / looks, size=shape)


def test_ca_threshold_factor_known_values():
    # N (pfa^(-1/N) - 1): N = 16, pfa = 1e-4 -> 16 (10^(1/4) - 1) = 12.4525...
    assert cfar_threshold_factor(16, 1e-4) == pytest.approx(16 * (10**0.25 - 1), rel=1e-12)
    # many training cells -> the clairvoyant -ln(pfa)
    assert cfar_threshold_factor(10**7, 1e-3) == pytest.approx(-np.log(1e-3), rel=1e-5)
    # the L-look (Beta) form reduces to the closed form for one look and exceeds nothing for L > 1
    for n in (8, 24, 96):
        p = 1e-3
        a16 = cfar_threshold_factor(n, p, n_looks=16)
        beta = a16 / n
        from scipy import special

        assert special.betaincc(16, 16 * n, beta / (1 + beta)) == pytest.approx(p, rel=1e-8)
    assert os_pfa(os_threshold_factor(24, 18, 1e-4), 24, 18) == pytest.approx(1e-4, rel=1e-9)


@pytest.mark.parametrize("pfa", [1e-3, 1e-4])
def test_ca_cfar_1d_holds_design_pfa(rng, pfa):
    power = exp_power(rng, (200, 20_000))  # 4e6 cells
    mask, thr = ca_cfar(power, guard=2, train=12, pfa=pfa, axes=(-1,))
    assert thr.shape == power.shape
    assert mask.mean() == pytest.approx(pfa, rel=0.2)


@pytest.mark.parametrize("pfa", [1e-3, 1e-4])
def test_ca_cfar_2d_holds_design_pfa(rng, pfa):
    power = exp_power(rng, (16, 512, 512))  # 4.2e6 cells
    mask, _ = ca_cfar(power, guard=(1, 2), train=(3, 6), pfa=pfa, axes=(-2, -1))
    assert mask.mean() == pytest.approx(pfa, rel=0.2)
    # the edge columns (shrunken range windows) hold it as well
    edge = mask[..., :8].mean()
    assert edge == pytest.approx(pfa, rel=0.5 if pfa == 1e-4 else 0.3)


def test_window_cell_correlation_known_values():
    # periodic Hann: w^2 = 3/8 - cos/2 + cos(2.)/8 -> amplitude correlation 2/3 and 1/6
    hann = scaled_window("hann", 256)
    np.testing.assert_allclose(cell_power_correlation(hann, 256, 3), [1, 4 / 9, 1 / 36, 0], atol=1e-12)
    np.testing.assert_allclose(cell_power_correlation(np.ones(64), 64, 4), [1, 0, 0, 0, 0], atol=1e-12)
    # zero padding x2 with a rectangular window: half-bin neighbours, |sinc|^2 = (2 / pi)^2
    assert cell_power_correlation(np.ones(64), 128, 1)[1] == pytest.approx((2 / np.pi) ** 2, rel=1e-3)
    # two training cells 2 apart (guard 0, train 1): F = (2 + 2 rho(2)) / 2
    assert training_variance_factor((0,), (1,), [[1.0, 0.7, 0.3]]) == pytest.approx(1.3)
    assert training_variance_factor((1, 2), (4, 8), [[1.0], [1.0]]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="lag 0"):
        training_variance_factor((1,), (2,), [[0.5, 0.2]])
    with pytest.raises(ValueError, match="one array per CFAR axis"):
        training_variance_factor((1, 2), (2, 4), [[1.0]])


def test_ca_cfar_holds_design_pfa_with_hann_windows(rng):
    """Hann x Hann makes neighbouring cells correlated: the textbook factor lets through ~1.45x
    the design P_fa; with the windows' cell correlation the CFAR holds it."""
    n_frames, n_doppler, n_range = 250, 64, 256  # 4.1e6 cells
    w_d, w_r = scaled_window("hann", n_doppler), scaled_window("hann", n_range)
    x = rng.standard_normal((n_frames, n_doppler, n_range)) + 1j * rng.standard_normal(
        (n_frames, n_doppler, n_range)
    )
    power = np.abs(np.fft.fft2(x * w_d[:, None] * w_r[None, :] / np.sqrt(2))) ** 2
    guard, train, pfa = (1, 2), (4, 8), 1e-4
    corr = map_cell_correlation(w_d, w_r, n_doppler, n_range, guard, train)
    inner = (slice(None), slice(None), slice(12, -12))  # away from the shrunken range edges
    mask, _ = ca_cfar(power, guard=guard, train=train, pfa=pfa, axes=(-2, -1), cell_correlation=corr)
    assert mask[inner].mean() == pytest.approx(pfa, rel=0.2)
    plain, _ = ca_cfar(power, guard=guard, train=train, pfa=pfa, axes=(-2, -1))
    assert plain[inner].mean() > 1.25 * pfa


def test_ca_cfar_after_channel_integration_holds_design_pfa(rng):
    power = exp_power(rng, (16, 256, 256), looks=16)  # 1e6 cells, 16 channels averaged
    mask, _ = ca_cfar(power, guard=(1, 2), train=(3, 6), pfa=1e-3, axes=(-2, -1), n_looks=16)
    assert mask.mean() == pytest.approx(1e-3, rel=0.2)
    # the one-look factor would be far too conservative here
    wrong, _ = ca_cfar(power, guard=(1, 2), train=(3, 6), pfa=1e-3, axes=(-2, -1))
    assert wrong.mean() < 1e-4


@pytest.mark.parametrize("pfa", [1e-3, 1e-4])
def test_os_cfar_1d_holds_design_pfa(rng, pfa):
    power = exp_power(rng, (100, 20_000))  # 2e6 cells
    mask, _ = os_cfar(power, guard=1, train=12, pfa=pfa, axes=(-1,))
    assert mask.mean() == pytest.approx(pfa, rel=0.2)


def test_os_cfar_after_channel_integration_holds_design_pfa(rng):
    power = exp_power(rng, (100, 20_000), looks=4)  # 2e6 cells, 4 channels averaged
    mask, _ = os_cfar(power, guard=1, train=8, pfa=1e-3, axes=(-1,), n_looks=4)
    assert mask.mean() == pytest.approx(1e-3, rel=0.2)


def test_os_cfar_2d_holds_design_pfa_and_low_rank_edges(rng):
    power = exp_power(rng, (8, 384, 384))  # 1.2e6 cells
    mask, _ = os_cfar(power, guard=1, train=3, pfa=1e-3, axes=(-2, -1))
    assert mask.mean() == pytest.approx(1e-3, rel=0.2)
    p1 = exp_power(rng, (100, 20_000))
    low, _ = os_cfar(p1, guard=1, train=12, pfa=1e-3, rank=6, axes=(-1,))  # rank below half: +inf padding
    assert low.mean() == pytest.approx(1e-3, rel=0.2)
    assert low[:, :13].mean() == pytest.approx(1e-3, rel=0.5)


def test_noise_rise_cfar_stays_at_design_fixed_threshold_explodes(rng):
    """The paper's Radar C (CFAR) vs Radar B (fixed threshold) contrast."""
    pfa = 1e-4
    clean = exp_power(rng, (16, 512, 512))
    raised = exp_power(rng, (16, 512, 512)) * 10 ** (6 / 10)  # noise floor +6 dB
    floor_db = 10 * np.log10(clean.mean())
    # fixed level k dB above the clean floor, set once so the clean P_fa is the design one
    level = calibrate_fixed_threshold(floor_db, 10 * np.log10(-np.log(pfa)))
    fa_fixed_clean = fixed_threshold(10 * np.log10(clean), level).mean()
    fa_fixed_raised = fixed_threshold(10 * np.log10(raised), level).mean()
    fa_cfar_raised = ca_cfar(raised, guard=(1, 2), train=(3, 6), pfa=pfa, axes=(-2, -1))[0].mean()
    assert fa_fixed_clean == pytest.approx(pfa, rel=0.2)
    assert fa_cfar_raised == pytest.approx(pfa, rel=0.2)
    # exp(-ln(1/pfa) / 10^0.6) = pfa^(1/3.98) ~ 0.099: about three orders of magnitude more
    assert fa_fixed_raised == pytest.approx(pfa ** (10**-0.6), rel=0.05)
    assert fa_fixed_raised / fa_cfar_raised > 300


def test_cfar_finds_a_target_and_group_peaks_keeps_one_cell(rng):
    power = exp_power(rng, (64, 128))
    power[20, 50] = 1e4
    power[20, 51] = 2e3  # range spill of the same target
    power[19, 50] = 1e3
    mask, _ = ca_cfar(power, guard=(1, 2), train=(3, 6), pfa=1e-4, axes=(-2, -1))
    assert mask[20, 50] and mask[20, 51]
    peaks = group_peaks(mask, power)
    assert peaks[20, 50] and not peaks[20, 51] and not peaks[19, 50]


def test_cfar_bad_input_names_the_argument(rng):
    power = exp_power(rng, (32, 64))
    with pytest.raises(ValueError, match="larger than the map"):
        ca_cfar(power, guard=2, train=40, pfa=1e-3)
    with pytest.raises(ValueError, match="larger than the map"):
        os_cfar(power, guard=(10, 2), train=(8, 2), pfa=1e-3, axes=(-2, -1))
    for bad in (0.0, 1.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="pfa"):
            ca_cfar(power, pfa=bad)
    nan = power.copy()
    nan[3, 3] = np.nan
    with pytest.raises(ValueError, match="power contains NaN"):
        ca_cfar(nan, pfa=1e-3)
    with pytest.raises(ValueError, match="power contains NaN"):
        os_cfar(nan, pfa=1e-3)
    with pytest.raises(ValueError, match="fewer than the 2 CFAR axes"):
        ca_cfar(power[0], pfa=1e-3, axes=(-2, -1))
    with pytest.raises(ValueError, match="axes must name 1 or 2"):
        ca_cfar(power, pfa=1e-3, axes=(0, 1, 2))
    with pytest.raises(ValueError, match="rank"):
        os_cfar(power, guard=1, train=4, pfa=1e-3, rank=9)
    with pytest.raises(ValueError, match="guard"):
        ca_cfar(power, guard=-1, pfa=1e-3)
    with pytest.raises(ValueError, match="train"):
        ca_cfar(power, guard=1, train=(1, 2), pfa=1e-3)
    with pytest.raises(ValueError, match="power must be non-negative"):
        ca_cfar(10 * np.log10(power), pfa=1e-3)
    with pytest.raises(ValueError, match="n_looks"):
        ca_cfar(power, pfa=1e-3, n_looks=0)
    with pytest.raises(ValueError, match="level_db"):
        fixed_threshold(power, float("nan"))
    with pytest.raises(ValueError, match="noise_floor_db"):
        calibrate_fixed_threshold([np.nan], 10.0)
