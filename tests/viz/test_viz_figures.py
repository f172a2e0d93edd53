"""Matplotlib figures: the six signal maps (interference visible where it should be), the
noise-floor curve and the top view."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from _viz_synth import synth_adc
from matplotlib.figure import Figure

from ingest.manifest import parse_session
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.viz.figures import noise_floor_figure, signal_maps_figure, top_view_figure
from radarlab.viz.maps import frame_maps, map_scales, pick_compare_frames


@pytest.fixture(scope="module")
def adc():
    return synth_adc(np.random.default_rng(11), n_frames=4, interfered_frames=(2, 3), hit_chirps=(5, 6, 19))


def test_interfered_range_chirp_has_more_energy_in_hit_chirps(adc, tmp_path):
    ds, hits = adc
    clean, hit = frame_maps(ds.isel(frame=[0, 2]), ChainConfig())
    rc = hit.range_chirp_db  # (chirp, range), dB
    others = np.setdiff1d(np.arange(rc.sizes["chirp"]), hits)
    power = 10.0 ** (rc.values / 10.0)
    # all of the map: the bursts add energy on top of the (equal in every chirp) target echoes
    assert 10 * np.log10(power[list(hits)].mean() / power[others].mean()) > 2.0
    # away from the targets (> 3 m from 10 m and 25 m) the hit chirps carry > 10 dB more
    off = (np.abs(rc["range_m"].values - 10.0) > 3) & (np.abs(rc["range_m"].values - 25.0) > 3)
    ratio_db = 10 * np.log10(power[list(hits)][:, off].mean() / power[others][:, off].mean())
    assert ratio_db > 10.0
    # the clean frame shows no such contrast (< 1 dB) in the same chirps
    p0 = 10.0 ** (clean.range_chirp_db.values / 10.0)[:, off]
    assert abs(10 * np.log10(p0[list(hits)].mean() / p0[others].mean())) < 1.0

    fig = signal_maps_figure(ds, ds, clean_frame=0, interfered_frame=2)
    assert isinstance(fig, Figure)
    axes = [ax for ax in fig.axes if ax.images]
    assert len(axes) == 6
    shown = axes[4].images[0]  # row 2 (interfered), column 2 (range-chirp)
    # the picture is the map (range up, chirps across), on the clean frame's fixed colour scale
    np.testing.assert_array_equal(np.asarray(shown.get_array()), rc.values.T)
    scales = map_scales(clean)
    assert shown.get_clim() == pytest.approx(scales.range_chirp_db)
    # what the eye sees: colour-scale position of the hit columns is well above the others'
    lo, hi = scales.range_chirp_db
    level = np.clip((rc.values - lo) / (hi - lo), 0, 1).mean(axis=1)
    assert level[list(hits)].min() > level[others].max()
    # interfered row's range-Doppler noise floor is raised everywhere (horizontal bands)
    assert hit.noise_floor_db > clean.noise_floor_db + 6.0
    out = tmp_path / "six_maps.png"
    fig.savefig(out, dpi=60)
    assert out.stat().st_size > 10_000


def test_noise_floor_figure_power_average():
    nf = xr.DataArray(
        [-10.0, -10.0, -7.0, -13.0],
        dims="frame",
        coords={
            "frame": np.arange(4),
            "frame_time_s": ("frame", np.arange(4) / 15.0),
            "active_interferers": ("frame", [0, 0, 1, 1]),
        },
        name="noise_floor_db",
    )
    fig = noise_floor_figure({"measured": nf, "simulated": nf + 1.0}, x="time")
    ax_t, ax_n = fig.axes[:2]
    assert len(ax_t.lines) == 2 and len(ax_n.lines) == 2
    x, y = ax_n.lines[0].get_data()
    expected_1 = 10 * np.log10((10**-0.7 + 10**-1.3) / 2)  # power mean, not the dB mean (-10)
    np.testing.assert_allclose(x, [0, 1])
    np.testing.assert_allclose(y, [-10.0, expected_1])
    np.testing.assert_allclose(ax_t.lines[0].get_data()[0], np.arange(4) / 15.0)
    fig_db = noise_floor_figure(nf, how="db")
    np.testing.assert_allclose(fig_db.axes[1].lines[0].get_data()[1], [-10.0, -10.0])
    with pytest.raises(ValueError, match="how"):
        noise_floor_figure(nf, how="median")


def test_top_view_figure(adc, tmp_path):
    ds, _ = adc
    session = parse_session(
        {
            "name": "tv",
            "environment": "field",
            "radar": "A",
            "targets": [{"name": "cr20", "rcs_dbsm": 10.0, "range_m": 20.0, "azimuth_deg": 30.0}],
            "interferers": [
                {
                    "id": 1,
                    "array": 1,
                    "range_m": 5.0,
                    "azimuth_deg": -10.0,
                    "erp_dbm": 14.17,
                    "waveform": "LRR",
                    "emulates": {"range_m": 55.0, "erp_dbm": 35.0},
                },
                {
                    "id": 2,
                    "array": 2,
                    "range_m": 10.0,
                    "azimuth_deg": 0.0,
                    "erp_dbm": 14.17,
                    "waveform": "LRR",
                },
            ],
        },
        tmp_path / "session.toml",
    )
    det = process(ds, ChainConfig())["detections"].to_dataset()
    fig = top_view_figure(session, det, frames=[0], show_emulated=True)
    ax = fig.axes[0]
    by_label = {line.get_label(): line for line in ax.lines}
    ty, tx = by_label["reference targets"].get_data()
    np.testing.assert_allclose([tx[0], ty[0]], [20 * np.cos(np.radians(30)), 20 * np.sin(np.radians(30))])
    iy, ix = by_label["interferers, array 1"].get_data()
    np.testing.assert_allclose(np.hypot(ix, iy), [5.0])
    ey, ex = by_label["emulated positions, array 1"].get_data()
    np.testing.assert_allclose(np.hypot(ex, ey), [55.0])
    assert ax.get_xlim()[0] > ax.get_xlim()[1]  # y to the left is drawn leftwards
    offsets = ax.collections[0].get_offsets()
    n0 = int((det["detection_frame"].values == 0).sum())
    assert offsets.shape == (n0, 2) and n0 >= 2
    np.testing.assert_allclose(
        np.sort(np.hypot(offsets[:, 0], offsets[:, 1])),
        np.sort(det["range_m"].values[det["detection_frame"].values == 0]),
    )
    fig.savefig(tmp_path / "top.png", dpi=50)
    plain = top_view_figure(session).axes[0]
    assert "emulated positions, array 1" not in {line.get_label() for line in plain.lines}
    assert plain.get_ylim()[1] == pytest.approx(1.1 * 20.0)  # framed by the farthest object drawn


def test_pick_compare_frames():
    assert pick_compare_frames(np.array([0, 0, 3, 5, 5, 0])) == (0, 3)
    # among the frames with the most active, the one interference actually hit hardest
    assert pick_compare_frames(np.array([0, 0, 3, 5, 5, 0]), np.array([-20, -20, -15, -19, -12, -20.0])) == (
        0,
        4,
    )
    assert pick_compare_frames(np.array([2, 2])) == (None, 0)
    assert pick_compare_frames(np.array([0, 0])) == (0, None)
    assert pick_compare_frames(np.array([-1, -1, -1]), np.array([-20.0, -10.0, -25.0])) == (2, 1)
    assert pick_compare_frames(np.array([-1, -1])) == (None, None)
    # frames with lost chirps are passed over while a complete one exists
    complete = np.array([False, True, True, False, True, True])
    assert pick_compare_frames(
        np.array([0, 0, 3, 5, 5, 5]), np.array([-20, -20, -15, -5, -12, -13.0]), complete
    ) == (1, 4)
    assert pick_compare_frames(np.array([0, 5]), None, np.array([False, False])) == (0, 1)
