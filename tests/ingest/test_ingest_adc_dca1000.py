"""DCA1000 raw files: exact round trips through the writer for every layout, TDM-MIMO virtual
channels, rollover files, packet headers kept in the file, partial frames, RX masks, bad sizes,
laziness (integer keys drop axes, dask chunks) and a multi-GB sparse capture in bounded memory."""

from __future__ import annotations

import itertools
import tracemalloc
import warnings

import numpy as np
import pytest
from _adc_waveforms import SMALL_MIMO

from ingest.dca1000 import open_dca1000, rollover_files
from ingest.dca1000_writer import write_dca1000
from radarlab.datasets import validate_adc
from radarlab.errors import InputError
from radarlab.waveform import Waveform

WF = SMALL_MIMO
FRAME_BYTES = 8 * 4 * 64 * 4  # chirps x RX x samples x (I, Q int16)


def _cube(rng, frames=3, loops=4, channels=8, samples=64, real=False):
    shape = (frames, loops, channels, samples)
    c = rng.integers(-4000, 4000, shape).astype(np.float64)
    return c if real else c + 1j * rng.integers(-4000, 4000, shape)


@pytest.mark.parametrize(
    "scheme, iq_order, offset_binary",
    list(itertools.product(["two_lane", "four_lane", "iq_pairs"], ["IQ", "QI"], [False, True])),
)
def test_every_layout_round_trips_exactly(tmp_path, rng, scheme, iq_order, offset_binary):
    cube = _cube(rng)
    layout = {"scheme": scheme, "iq_order": iq_order, "offset_binary": offset_binary}
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, **layout)
    ds = open_dca1000([path], waveform=WF, options={"layout": layout})
    validate_adc(ds)
    assert ds["adc"].dtype == np.complex64
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert ds.attrs["iq_order"] == iq_order and ds.attrs["layout_scheme"] == scheme


def test_real_samples_round_trip(tmp_path, rng):
    cube = _cube(rng, real=True)
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, complex=False)
    ds = open_dca1000([path], waveform=WF.replace(complex_if=False), options={"layout": {"complex": False}})
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert ds.attrs["complex_if"] == 0


def test_tdm_mimo_chirps_become_virtual_channels(tmp_path):
    # raw chirp order: loop 0 TX-a, loop 0 TX-b, loop 1 TX-a ...; a chirp's value encodes (loop, tx slot, rx)
    raw = np.zeros((1, 8, 4, 64), complex)
    for c in range(8):
        for r in range(4):
            raw[0, c, r, :] = 100 * (c // 2) + 10 * (c % 2) + r
    cube = raw.reshape(1, 4, 2, 4, 64).reshape(1, 4, 8, 64)
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2)
    ds = open_dca1000([path], waveform=WF, options={"layout": {"tx_order": [0, 2]}})
    assert ds.sizes == {"frame": 1, "chirp": 4, "channel": 8, "sample": 64}
    assert ds["tx"].values.tolist() == [0, 0, 0, 0, 2, 2, 2, 2]
    assert ds["rx"].values.tolist() == [0, 1, 2, 3, 0, 1, 2, 3]
    got = ds["adc"].isel(frame=0, sample=0).values.real
    assert got[3, 5] == 300 + 10 + 1  # loop 3, second TX slot, RX 1
    # TDM loops are n_tx * PRI apart
    np.testing.assert_allclose(np.diff(ds["chirp_time_s"].values), 2 * WF.pri_s)


def test_rollover_files_read_as_one_stream(tmp_path, rng):
    cube = _cube(rng, frames=5)
    files = write_dca1000(tmp_path / "adc_data_Raw_0.bin", cube, n_tx=2, rollover_bytes=3000)
    assert len(files) == -(-5 * FRAME_BYTES // 3000)
    assert rollover_files(files[0]) == files
    ds = open_dca1000([files[0]], waveform=WF)
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert len(ds.attrs["source_files"]) == len(files)


def test_packet_headers_in_file_are_detected_and_lost_packets_flagged(tmp_path, rng):
    cube = _cube(rng, frames=4)
    payload = 1456
    files = write_dca1000(
        tmp_path / "adc_data_Raw_0.bin",
        cube,
        n_tx=2,
        packet_headers=True,
        payload_bytes=payload,
        drop_packets=[7],
        rollover_bytes=10_000,
    )
    ds = open_dca1000([files[0]], waveform=WF)
    assert ds.attrs["packet_headers"] == 1 and ds.attrs["lost_packets"] == 1
    assert ds.attrs["lost_bytes"] == payload
    lost = np.zeros(4 * FRAME_BYTES // 2, bool)
    lost[7 * payload // 2 : 8 * payload // 2] = True
    expected = cube.astype(np.complex64)
    got = ds["adc"].values
    # chirps that overlap the lost packet are invalid; all others decode exactly
    chirp_bytes = 4 * 64 * 4
    bad_raw = set(range(7 * payload // chirp_bytes, -(-8 * payload // chirp_bytes)))
    valid = ds["valid"].values
    for f in range(4):
        for loop in range(4):
            raw = {f * 8 + loop * 2, f * 8 + loop * 2 + 1}
            assert valid[f, loop] == (not raw & bad_raw)
            if valid[f, loop]:
                np.testing.assert_array_equal(got[f, loop], expected[f, loop])


def test_trailing_partial_frame_is_dropped_with_a_warning_or_kept(tmp_path, rng):
    cube = _cube(rng, frames=2)
    extra = 3 * 4 * 64 * 4 + 100  # three whole chirps and a bit
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, trailing_bytes=extra)
    with pytest.warns(UserWarning, match=f"partial frame of {extra} bytes"):
        ds = open_dca1000([path], waveform=WF)
    assert ds.sizes["frame"] == 2 and "valid" not in ds.coords
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        kept = open_dca1000([path], waveform=WF, partial=True)
    assert kept.sizes["frame"] == 3
    # three whole chirps = loop 0 (both TX) complete, loop 1 only half: loops 1.. invalid
    assert kept["valid"].values.tolist() == [[True] * 4, [True] * 4, [True, False, False, False]]
    np.testing.assert_array_equal(kept["adc"].values[:2], cube.astype(np.complex64))


def test_file_shorter_than_a_frame_names_sizes_and_likely_cause(tmp_path, rng):
    cube = _cube(rng, frames=1, channels=4)  # written with 2 RX per TX, opened as 4 RX
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, rx_mask=[0, 1])
    with pytest.raises(InputError) as err:
        open_dca1000([path], waveform=WF)
    msg = str(err.value)
    assert f"{FRAME_BYTES // 2} bytes" in msg and f"needs {FRAME_BYTES} bytes" in msg
    assert "2 RX channels instead of 4" in msg and "\n" not in msg
    ok = open_dca1000([path], waveform=WF, options={"layout": {"rx_mask": [0, 1]}})
    np.testing.assert_array_equal(ok["adc"].values, cube.astype(np.complex64))


def test_complex_real_mixup_is_named(tmp_path, rng):
    cube = _cube(rng, frames=1, real=True)
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, complex=False)
    with pytest.raises(InputError, match="complex/real mode"):
        open_dca1000([path], waveform=WF)


def test_disabled_rx_kept_as_constant_slots_are_not_data(tmp_path, rng):
    cube = _cube(rng, frames=2, channels=4)  # RX 0 and 2 enabled
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, rx_mask=[0, 2], rx_slots=4, fill_word=0)
    ds = open_dca1000([path], waveform=WF, options={"layout": {"rx_mask": [0, 2]}})
    assert ds["rx"].values.tolist() == [0, 2, 0, 2] and ds.attrs["n_rx"] == 2
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))


def test_contradictory_config_and_layout_names_the_option(tmp_path, rng):
    cfg = tmp_path / "profile.cfg"
    cfg.write_text(
        "channelCfg 15 5 0\nadcCfg 2 1\nadcbufCfg -1 0 1 1 1\n"
        "profileCfg 0 77 100 6 60 0 0 30 1 64 10000 0 0 30\n"
        "chirpCfg 0 0 0 0 0 0 0 1\nchirpCfg 1 1 0 0 0 0 0 4\nframeCfg 0 1 4 0 100 1 0\n"
    )
    (path,) = write_dca1000(tmp_path / "adc_data.bin", _cube(rng, frames=1), n_tx=2, iq_order="QI")
    ds = open_dca1000([path], config=cfg)  # sample swap from adcbufCfg
    assert ds.attrs["iq_order"] == "QI" and ds["tx"].values.tolist()[-1] == 2
    with pytest.raises(InputError, match="iq_order"):
        open_dca1000([path], config=cfg, options={"layout": {"iq_order": "IQ"}})
    # found beside the file when none is given
    assert open_dca1000([path]).attrs["config_file"] == str(cfg)


def test_integer_keys_drop_axes_and_chunks_give_dask(tmp_path, rng):
    cube = _cube(rng, frames=6).astype(np.complex64)
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2)
    ds = open_dca1000([path], waveform=WF)
    adc = ds["adc"]
    np.testing.assert_array_equal(adc.isel(frame=1, channel=2).values, cube[1, :, 2])
    np.testing.assert_array_equal(adc.isel(frame=-1, chirp=3, sample=5).values, cube[-1, 3, :, 5])
    np.testing.assert_array_equal(adc.isel(frame=slice(5, 0, -2)).values, cube[5:0:-2])
    assert adc.isel(frame=slice(3, 3)).shape == (0, 4, 8, 64)
    lazy = ds.chunk({"frame": 2})
    assert lazy["adc"].chunks[0] == (2, 2, 2)
    np.testing.assert_array_equal(lazy["adc"].sum("frame").values, cube.sum(axis=0))


def test_source_file_is_not_modified(tmp_path, rng):
    (path,) = write_dca1000(tmp_path / "adc_data.bin", _cube(rng, frames=2), n_tx=2)
    before = path.read_bytes()
    ds = open_dca1000([path], waveform=WF)
    ds["adc"].values  # noqa: B018 - read everything
    assert path.read_bytes() == before


def test_multi_gigabyte_capture_opens_lazily_and_reduces_in_bounded_memory(tmp_path, rng):
    wf = Waveform(
        carrier_hz=77e9,
        slope_hz_per_s=30e12,
        sample_rate_hz=10e6,
        n_samples=256,
        chirp_duration_s=30e-6,
        pri_s=40e-6,
        n_chirps=256,
        frame_rate_hz=10.0,
        n_rx=4,
    )
    frame_bytes = 256 * 4 * 256 * 4  # 1 MiB per frame
    path = tmp_path / "adc_data.bin"
    head = _cube(rng, frames=4, loops=256, channels=4, samples=256)
    write_dca1000(path, head)
    with open(path, "r+b") as fh:  # sparse: 6 GiB that take no disk space
        fh.truncate(6 * 1024 * frame_bytes)
    tracemalloc.start()
    ds = open_dca1000([path], waveform=wf)
    opened_peak = tracemalloc.get_traced_memory()[1]
    assert ds.sizes["frame"] == 6 * 1024
    assert opened_peak < 8 << 20  # opening read nothing of the 6 GiB
    try:
        from radarlab.chain.pipeline import process

        tracemalloc.reset_peak()
        result = process(ds, frames=slice(0, 8))
        assert result["maps"].sizes["frame"] == 8
    except ImportError:
        tracemalloc.reset_peak()
        for f in range(8):
            np.abs(np.fft.fft(ds["adc"].isel(frame=f).values, axis=-1)).mean()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 256 << 20  # bounded: a few frame blocks, not the 12 GiB complex cube
    np.testing.assert_array_equal(ds["adc"].isel(frame=3).values, head[3].astype(np.complex64))
    assert not ds["adc"].isel(frame=5000).values.any()


def test_writer_quantizes_float_samples_on_request(tmp_path, rng):
    x = rng.normal(0, 2e4, (1, 4, 8, 64)) + 1j * rng.normal(0, 2e4, (1, 4, 8, 64))
    with pytest.raises(ValueError, match="integers in the int16 range"):
        write_dca1000(tmp_path / "a.bin", x, n_tx=2)
    (path,) = write_dca1000(tmp_path / "a.bin", x, n_tx=2, quantize=True)
    want = np.clip(np.round(x.real), -32768, 32767) + 1j * np.clip(np.round(x.imag), -32768, 32767)
    np.testing.assert_array_equal(open_dca1000([path], waveform=WF)["adc"].values, want.astype(np.complex64))
    with pytest.raises(ValueError, match="imaginary parts"):
        write_dca1000(tmp_path / "b.bin", np.round(x), n_tx=2, complex=False, quantize=True)
