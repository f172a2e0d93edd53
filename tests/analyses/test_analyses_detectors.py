"""CA-CFAR against a fixed threshold on hand-made range-Doppler maps."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.detectors import detector_outcomes, detector_steps, fixed_margin_db


def _maps(rng, rise_db=10.0, target_db=25.0):
    n_frame, n_dop, n_rng = 20, 32, 128
    act = np.r_[[0] * 10, [5] * 10]
    mean = np.where(act > 0, 10 ** (rise_db / 10), 1.0)[:, None, None]
    p = rng.exponential(1.0, (n_frame, n_dop, n_rng)) * mean
    p[:, 16, 40] += 10 ** (target_db / 10)  # static target at 20 m
    coords = {"frame": np.arange(n_frame), "active_interferers": ("frame", act)}
    rd = xr.DataArray(
        10 * np.log10(p),
        dims=("frame", "doppler", "range"),
        coords={
            **coords,
            "range_m": ("range", np.arange(n_rng) * 0.5),
            "velocity_mps": ("doppler", (np.arange(n_dop) - 16) * 0.1),
        },
        attrs={"units": "dB", "n_looks": 1},
    )
    floor = xr.DataArray(10 * np.log10(mean[:, 0, 0]), dims="frame", coords=coords)
    return rd, floor, n_dop * n_rng


def test_fixed_margin_matches_the_exponential_tail():
    # one look: P(X > a * mean) = exp(-a) -> a = ln(1 / pfa)
    assert fixed_margin_db(1e-4) == pytest.approx(10 * np.log10(np.log(1e4)))
    assert fixed_margin_db(1e-4, 4) < fixed_margin_db(1e-4, 1)
    with pytest.raises(ValueError):
        fixed_margin_db(0.0)


def test_cfar_holds_false_alarms_while_the_fixed_threshold_floods(rng):
    rd, floor, n_cells = _maps(rng)
    out = detector_outcomes(rd, floor, [20.0], target_names=["cr20"], pfa=1e-4)
    assert out.attrs["fixed_level_db"] == pytest.approx(fixed_margin_db(1e-4))
    steps = detector_steps(out)
    fa = steps["det_false_per_frame"]
    expected = 1e-4 * n_cells  # 0.41 false cells per frame at the design P_fa
    assert fa.sel(detector="ca_cfar").values.max() < 5 * expected + 1
    assert fa.sel(detector="fixed").values[0] < 5 * expected + 1
    # 10 dB up, the fixed level is 9.64 dB over the clean mean: exp(-0.92 * 10 / 10) ~ 40 % of cells
    # cross; after peak grouping still hundreds per frame
    assert fa.sel(detector="fixed").values[1] > 100
    assert steps["det_detection_rate"].values.min() == 1.0


def test_a_weak_target_is_lost_by_cfar_when_the_floor_rises(rng):
    rd, floor, _ = _maps(rng, rise_db=15.0, target_db=18.0)
    steps = detector_steps(detector_outcomes(rd, floor, [20.0, 50.0], pfa=1e-4))
    rate = steps["det_detection_rate"].sel(detector="ca_cfar")
    # clean: 18 dB over a ~9.7 dB CFAR level; 15 dB up: 3 dB over the local noise
    assert rate.isel(target=0).values[0] == 1.0
    assert rate.isel(target=0).values[1] < 0.3
    assert rate.isel(target=1).values.max() <= 0.2  # nothing at 50 m


def test_outcomes_taken_in_frame_blocks_equal_the_whole_map(rng, monkeypatch):
    import analyses.detectors as detectors

    rd, floor, n_cells = _maps(rng, rise_db=12.0, target_db=20.0)
    whole = detector_outcomes(rd, floor, [20.0, 50.0], pfa=1e-3)
    monkeypatch.setattr(detectors, "_BLOCK_CELLS", 3 * n_cells)  # blocks of 3 frames, last one of 2
    blocked = detector_outcomes(rd, floor, [20.0, 50.0], pfa=1e-3)
    xr.testing.assert_identical(whole, blocked)
    assert whole["n_false"].sum() > 0 and whole["detected"].any()


@pytest.mark.parametrize("shape", [(3, 8, 11), (2, 1, 5), (2, 2, 3), (1, 5, 1)])
@pytest.mark.parametrize("density", [0.02, 0.3, 1.0])
def test_peak_cells_keeps_exactly_the_cells_group_peaks_keeps(shape, density):
    from radarlab.chain.peaks import group_peaks, peak_cells

    rng = np.random.default_rng(7)
    mask = rng.random(shape) < density
    power = rng.integers(0, 4, shape).astype(np.float64)  # few levels: many ties between neighbours
    expected = np.nonzero(group_peaks(mask, power, axes=(-2, -1)))
    got = peak_cells(mask, power)
    for e, g in zip(expected, got):
        np.testing.assert_array_equal(g, e)


def test_peak_cells_known_answer_wraps_doppler_and_leaves_range_open():
    from radarlab.chain.peaks import peak_cells

    mask = np.zeros((1, 4, 5), dtype=bool)
    power = np.zeros((1, 4, 5))
    mask[0, [0, 3], 2] = True  # neighbours across the Doppler wrap: only the stronger is a peak
    power[0, [0, 3], 2] = [5.0, 7.0]
    mask[0, 1, 4] = True  # alone at the last range cell: a peak (nothing beyond the edge)
    power[0, 1, 4] = 1.0
    mask[0, 1, 0] = True  # range 0 does not wrap to range 4: a peak of its own
    power[0, 1, 0] = 0.5
    f, d, r = peak_cells(mask, power)
    assert list(zip(f.tolist(), d.tolist(), r.tolist())) == [(0, 1, 0), (0, 1, 4), (0, 3, 2)]


def test_outcomes_equal_a_frame_by_frame_reference_with_group_peaks(rng):
    """detector_outcomes against the plain definition: per frame, the chain's CA-CFAR and fixed
    masks, group_peaks, peaks off every target's gate counted, target hit at |Doppler| <= 1 bin."""
    from radarlab.chain.cfar import ca_cfar
    from radarlab.chain.peaks import group_peaks
    from radarlab.chain.threshold import fixed_threshold

    rd, floor, _ = _maps(rng, rise_db=12.0, target_db=20.0)
    out = detector_outcomes(rd, floor, [20.0, 50.0], pfa=1e-3)
    ranges = rd["range_m"].values
    near = np.abs(ranges[None, :] - np.array([20.0, 50.0])[:, None]) <= 1.5
    slow = np.abs(np.arange(rd.sizes["doppler"]) - 16) <= 1
    for k in range(rd.sizes["frame"]):
        power_db = rd.values[k].astype(np.float64)
        power = 10.0 ** (power_db / 10.0)
        masks = [
            ca_cfar(power, guard=(2, 2), train=(4, 8), pfa=1e-3, axes=(-2, -1))[0],
            fixed_threshold(power_db, out.attrs["fixed_level_db"]),
        ]
        for i, mask in enumerate(masks):
            peaks = group_peaks(mask, power, axes=(-2, -1))
            assert out["n_false"].values[i, k] == peaks[:, ~near.any(axis=0)].sum()
            for j in range(2):
                assert out["detected"].values[i, k, j] == peaks[np.ix_(slow, near[j])].any()
    assert (
        out["n_false"].values.sum() > 0 and out["detected"].values.any() and not out["detected"].values.all()
    )
