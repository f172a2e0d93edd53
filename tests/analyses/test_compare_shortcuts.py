"""The shortcuts that make ``radarlab compare`` fast give the numbers of the long way, bit for
bit: the detectors run once per distinct twin frame (:func:`analyses.curves.adc_curves` with
``maps`` / ``map_index``) and the mitigation evaluation in large frame blocks."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import xarray as xr

from analyses.curves import adc_curves
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import adc_dataset
from radarlab.physics import SPEED_OF_LIGHT_M_PER_S
from radarlab.waveform import Waveform

WF = Waveform(
    carrier_hz=76.889e9,
    slope_hz_per_s=26e12,
    sample_rate_hz=25e6,
    n_samples=128,
    chirp_duration_s=18.88e-6,
    pri_s=27.4e-6,
    n_chirps=32,
    frame_rate_hz=15.0,
    n_rx=2,
)
TARGET_M = 20.0


def _distinct_maps(rng: np.random.Generator) -> xr.Dataset:
    """The chain's maps of 8 frames: 4 of noise and a target, 4 with the noise 6 dB up (their
    ``active_interferers`` labels are left at 0, as the twin's distinct frames are)."""
    n = 8
    scale = np.sqrt(np.where(np.arange(n) >= 4, 10**0.6, 1.0))[:, None, None, None]
    shape = (n, WF.n_chirps, 2, WF.n_samples)
    noise = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)) / np.sqrt(2) * scale
    beat_hz = 2 * TARGET_M * WF.slope_hz_per_s / SPEED_OF_LIGHT_M_PER_S
    tone = 0.4 * np.exp(2j * np.pi * beat_hz * np.arange(WF.n_samples) / WF.sample_rate_hz)
    ds = adc_dataset((noise + tone).astype(np.complex64), WF, active_interferers=np.zeros(n, np.int32))
    proc = process(ds, ChainConfig(), target_ranges_m=[TARGET_M])["maps"].to_dataset()
    return proc[["noise_floor_db", "reference_snr_db", "range_doppler"]].load()


def test_curves_from_distinct_maps_equal_the_curves_from_every_map(rng):
    distinct = _distinct_maps(rng)
    # 30 frames in twin order: 15 clean ones repeating the 4 clean maps, 15 with 5 active
    # repeating the 4 noisy ones, in an order that is not sorted
    index = np.r_[rng.integers(0, 4, 15), rng.integers(4, 8, 15)]
    active = np.r_[np.zeros(15, np.int32), np.full(15, 5, np.int32)]
    full = distinct.isel(frame=index).assign_coords(
        frame=np.arange(100, 130), active_interferers=("frame", active)
    )
    session = SimpleNamespace(targets=[SimpleNamespace(name="cr")], waveform=WF, interferers=())

    long_way, w_long = adc_curves(full, session)
    short, w_short = adc_curves(
        full.drop_vars("range_doppler"), session, maps=distinct["range_doppler"], map_index=index
    )

    assert w_short == w_long
    assert short.identical(long_way)
    # and the step the shortcut must get right is there: 5 active raise the floor by 6 dB
    assert abs(float(short["noise_rise_db"].sel(step=1)) - 6.0) < 0.5
    assert short["det_false_per_frame"].sizes["detector"] == 2


def test_maps_without_their_index_are_refused(rng):
    distinct = _distinct_maps(rng)
    session = SimpleNamespace(targets=[SimpleNamespace(name="cr")], waveform=WF, interferers=())
    try:
        adc_curves(distinct, session, maps=distinct["range_doppler"])
    except ValueError as err:
        assert "map_index" in str(err)
    else:
        raise AssertionError("maps without map_index were accepted")


def test_mitigation_frames_do_not_depend_on_the_block_size():
    """compare evaluates the mitigations in blocks of several MiB (analyses.comparison); every
    method, the burst mask and the floor work frame by frame, so one frame per block and all
    frames in one block give the same numbers, bit for bit; and they show the mitigations at
    work (where the interference raised the floor by over 3 dB, every method lowers it by over
    3 dB)."""
    from analyses.mitigation_eval import EVAL_METHODS, mitigation_frames
    from tests._mitigation_sim import TARGET_RANGE_M as CR_M
    from tests._mitigation_sim import scene, simulate, small_host, usrr_interferers

    host = small_host(n_chirps=16)
    itf = usrr_interferers(host, [28e12, 30e12, 32e12], inr_db=30.0)
    ds, _ = simulate(host, scene(itf, clean_frames=2), n_frames=6)
    one = mitigation_frames(ds, target_ranges_m=[CR_M], frames_per_block=1)
    some = mitigation_frames(ds, target_ranges_m=[CR_M], frames_per_block=4)
    whole = mitigation_frames(ds, target_ranges_m=[CR_M], frames_per_block=6)
    assert list(one["mitigation"].values) == list(EVAL_METHODS)
    assert one.identical(some) and one.identical(whole)
    floor = one["noise_floor_db"].values  # (mitigation, frame), dB
    clean = floor[0, :2].max()
    hit = floor[0] > clean + 3.0  # frames whose unmitigated floor rose by more than 3 dB
    assert hit.sum() >= 2
    for k, m in enumerate(EVAL_METHODS[1:], start=1):
        assert (floor[k, hit] < floor[0, hit] - 3.0).all(), m


def _figure_job(label: str, *, fail_in_child_of: int | None = None):
    """A job drawing one small figure whose PNG depends on ``label``; with ``fail_in_child_of``
    (a pid), it raises in any other process (a child that cannot render)."""
    import os

    from analyses.report import ReportFigure, _new_figure, figure_png_base64

    def job() -> ReportFigure:
        if fail_in_child_of is not None and os.getpid() != fail_in_child_of:
            raise RuntimeError("no rendering in the child")
        fig = _new_figure(figsize=(2, 1.5))
        ax = fig.subplots()
        ax.plot([0, 1, 2], [0, len(label), 1])
        ax.set_title(label)
        return ReportFigure(f"fig-{label}", f"caption {label}", figure_png_base64(fig))

    return job


def test_figures_drawn_in_a_child_are_the_figures_drawn_here():
    import os

    from analyses.compare_figures import BackgroundFigures
    from radarlab.children import can_fork

    jobs = [_figure_job("a"), _figure_job("bb"), _figure_job("ccc")]
    here = [job() for job in jobs]
    with BackgroundFigures(jobs, ["a note"]) as bg:
        assert bg.in_background == can_fork()
        pid = bg._pid
        got = bg.result()
    assert got == here  # ids, captions and PNG bytes
    assert len({f.png_base64 for f in got}) == 3
    assert bg.notes == ["a note"]
    if pid is not None:  # the child was reaped
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
        else:
            raise AssertionError("the child process was not reaped")


def test_a_child_that_fails_leaves_the_figures_to_this_process():
    import os

    from analyses.compare_figures import BackgroundFigures

    jobs = [_figure_job("a", fail_in_child_of=os.getpid()), _figure_job("b")]
    with BackgroundFigures(jobs, []) as bg:
        got = bg.result()
    assert [f.id for f in got] == ["fig-a", "fig-b"]
    assert got == [job() for job in jobs]


def test_figures_never_collected_are_ended_with_their_child():
    import os

    from analyses.compare_figures import BackgroundFigures

    bg = BackgroundFigures([_figure_job("a")], [])
    pid = bg._pid
    bg.close()
    assert bg._pid is None and bg._fd is None
    if pid is not None:
        try:
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
        else:
            raise AssertionError("the child process was not reaped")
