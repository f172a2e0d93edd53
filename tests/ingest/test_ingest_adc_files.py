"""radarlab's own files (HDF5 via h5py, netCDF via h5netcdf) round-trip exactly; other HDF5
files go to the detection-table reader; OpenRadar .npy cubes load with their stated
parameters; TI MMWCAS cascade captures assemble the virtual array and read frame timing."""

from __future__ import annotations

import struct

import h5py
import numpy as np
import pytest
import xarray as xr
from _adc_waveforms import SMALL_MIMO

from ingest.dca1000 import open_dca1000
from ingest.dca1000_writer import write_dca1000, write_mmwcas
from ingest.hdf5 import open_hdf5, open_netcdf, write_hdf5
from ingest.mmwcas import MMWCAS_RX_ORDER, open_mmwcas, read_idx
from ingest.npycube import open_npy_cube
from radarlab.datasets import validate_adc
from radarlab.errors import InputError
from radarlab.io import write_netcdf
from radarlab.waveform import Waveform

WF = SMALL_MIMO
#: OpenRadar's stated parameters: 2500 ksps, 60 MHz/us, 128 samples, start 77.4201 GHz, idle 30 us,
#: ramp end 62 us, 128 chirps (loops), 2 TX, 4 RX
OPENRADAR = Waveform(
    carrier_hz=77.4201e9,
    slope_hz_per_s=60e12,
    sample_rate_hz=2.5e6,
    n_samples=128,
    chirp_duration_s=62e-6,
    pri_s=92e-6,
    n_chirps=256,
    frame_rate_hz=20.0,
    n_rx=4,
    n_tx=2,
)


@pytest.fixture()
def recording(tmp_path, rng):
    shape = (3, 4, 8, 64)
    cube = rng.integers(-3000, 3000, shape) + 1j * rng.integers(-3000, 3000, shape)
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, trailing_bytes=1024 * 3)
    return open_dca1000([path], waveform=WF, partial=True).load()


def test_hdf5_round_trip_is_exact_with_dimension_scales(recording, tmp_path):
    out = write_hdf5(recording, tmp_path / "rec.h5")
    back = open_hdf5([out])
    assert back["adc"].variable._data.__class__.__name__ == "LazilyIndexedArray"
    xr.testing.assert_identical(back.load(), recording)
    assert back["valid"].dtype == bool and isinstance(back.attrs["source_files"], list)
    validate_adc(back)
    with h5py.File(out) as f:  # generic HDF5 tools see named axes
        assert f["adc"].dims[0][0].name == "/frame" and f["adc"].dims[3][0].name == "/sample"
        assert isinstance(f["adc"].id.get_type(), h5py.h5t.TypeCompoundID) and f["adc"].dtype == np.complex64


def test_netcdf_round_trip_is_exact(recording, tmp_path):
    out = write_netcdf(recording, tmp_path / "rec.nc")
    back = open_netcdf([out]).load()
    np.testing.assert_array_equal(back["adc"].values, recording["adc"].values)
    assert back["adc"].dtype == np.complex64
    np.testing.assert_array_equal(back["valid"].values, recording["valid"].values)
    for key in ("carrier_hz", "slope_hz_per_s", "n_samples", "iq_order", "format"):
        assert back.attrs[key] == recording.attrs[key]


def test_foreign_hdf5_is_read_as_a_detection_table(tmp_path):
    dt = np.dtype(
        [
            ("frame", "i4"),
            ("time_s", "f8"),
            ("range_m", "f8"),
            ("azimuth_deg", "f8"),
            ("velocity_mps", "f8"),
            ("snr_db", "f8"),
        ]
    )
    table = np.zeros(4, dt)
    table["frame"] = [0, 0, 1, 2]
    table["range_m"] = [1.0, 2.0, 3.0, 4.0]
    path = tmp_path / "dets.h5"
    with h5py.File(path, "w") as f:
        f["dets"] = table
    ds = open_hdf5([path])
    assert ds.attrs["format"] == "h5table" and ds["range_m"].values.tolist() == [1.0, 2.0, 3.0, 4.0]


@pytest.mark.realdata
def test_openradar_cubes_load_with_their_stated_parameters(realdata):
    assets = realdata / "OpenRadar" / "assets"
    raw = np.load(assets / "doppler_example_1.npy")
    ds = open_npy_cube([assets / "doppler_example_1.npy"], waveform=OPENRADAR)
    assert ds.sizes == {"frame": 1, "chirp": 128, "channel": 8, "sample": 128}
    assert ds.attrs["uint16_bits_reinterpreted"] == 1
    # uint16 bit patterns of int16: 65433 -> -103
    first = raw[0, 0, 0]
    assert ds["adc"].values[0, 0, 0, 0] == complex(first.real, first.imag - 65536)
    assert ds["tx"].values.tolist() == [0] * 4 + [1] * 4
    np.testing.assert_allclose(np.diff(ds["chirp_time_s"].values[:2]), 2 * 92e-6)
    values = ds["adc"].values
    assert values.real.min() >= -32768 and values.real.max() < 32768 and abs(values.mean()) < 200
    single = open_npy_cube([assets / "simple_frame_1.npy"], waveform=OPENRADAR)
    assert single.sizes == {"frame": 1, "chirp": 128, "channel": 1, "sample": 128}
    with pytest.raises(InputError, match="256 samples per chirp but the waveform states 128"):
        open_npy_cube([assets / "doppler_example.npy"], waveform=OPENRADAR)
    with pytest.raises(InputError, match="carries no waveform"):
        open_npy_cube([assets / "simple_frame_1.npy"])


def test_mmwcas_cascade_assembles_the_virtual_array(tmp_path, rng):
    wf = WF.replace(n_samples=32, n_chirps=12, n_tx=3, n_rx=16)
    shape = (4, 4, 48, 32)
    cube = rng.integers(-3000, 3000, shape) + 1j * rng.integers(-3000, 3000, shape)
    files = write_mmwcas(tmp_path / "cascade", cube, n_tx=3, frame_period_us=66_000)
    assert sorted(f.name for f in files)[0] == "master_0000_data.bin"
    ds = open_mmwcas([tmp_path / "cascade" / "master_0000_data.bin"], waveform=wf)
    validate_adc(ds)
    assert ds.sizes == {"frame": 4, "chirp": 4, "channel": 48, "sample": 32}
    np.testing.assert_array_equal(ds["adc"].values, cube.astype(np.complex64))
    assert ds["rx"].values[:16].tolist() == list(MMWCAS_RX_ORDER)
    np.testing.assert_allclose(ds["frame_time_s"].values, [0, 0.066, 0.132, 0.198])
    # channel 0 is device RX 12 = slave3's RX0: its words sit at the start of slave3's file
    words = np.fromfile(tmp_path / "cascade" / "slave3_0000_data.bin", np.int16)
    assert ds["adc"].values[0, 0, 0, 0] == complex(words[0], words[1])
    recs, size = read_idx(tmp_path / "cascade" / "master_0000_idx.bin")
    assert len(recs) == 4 and size == 4 * 12 * 4 * 32 * 4 and recs["offset"][2] == 2 * size // 4


def test_mmwcas_timestamps_in_ns_or_us_give_the_same_frame_times(tmp_path):
    """TI's struct says ns, user tools read us: the unit whose frame interval matches the
    configured frame period is taken, or the one stated."""
    wf = WF.replace(n_samples=8, n_chirps=3, n_tx=3, n_rx=16, frame_rate_hz=15.0)
    cube = np.zeros((3, 1, 48, 8), complex)
    for unit in ("us", "ns"):
        write_mmwcas(tmp_path / unit, cube, n_tx=3, frame_period_us=66_667, timestamp_unit=unit)
        ds = open_mmwcas([tmp_path / unit], waveform=wf)
        np.testing.assert_allclose(ds["frame_time_s"].values, [0, 0.066667, 0.133334])
        assert f"({unit}, the unit whose frame interval matches" in ds.attrs["frame_time_source"]
    # stated: read the ns file as us, as told -- 1000x longer frame times
    ds = open_mmwcas([tmp_path / "ns"], waveform=wf, options={"timestamp_unit": "us"})
    np.testing.assert_allclose(ds["frame_time_s"].values[1], 66.667)
    with pytest.raises(InputError, match="timestamp_unit must be one of"):
        open_mmwcas([tmp_path / "ns"], waveform=wf, options={"timestamp_unit": "ms"})
    # an interval far from the configured period is kept, and the dataset says so
    ds = open_mmwcas([tmp_path / "us"], waveform=wf.replace(frame_rate_hz=5.0))
    assert "against the configured 200 ms" in ds.attrs["frame_time_source"]


def test_mmwcas_bad_inputs_are_named(tmp_path, rng):
    wf = WF.replace(n_samples=32, n_chirps=12, n_tx=3, n_rx=16)
    cube = np.zeros((2, 4, 48, 32), complex)
    folder = tmp_path / "cascade"
    write_mmwcas(folder, cube, n_tx=3)
    with pytest.raises(InputError, match="frames of 6144 bytes but this configuration's frame is 3072"):
        open_mmwcas([folder / "master_0000_data.bin"], waveform=wf.replace(n_samples=16))
    (folder / "slave2_0000_idx.bin").unlink()
    with pytest.raises(InputError, match="lacks slave2_0000_idx.bin"):
        open_mmwcas([folder], waveform=wf)
    head = struct.pack("<IIIIQ", 1, 1, 0, 9, 0)
    (folder / "master_0000_idx.bin").write_bytes(head)
    with pytest.raises(InputError, match="lists 9 frames"):
        read_idx(folder / "master_0000_idx.bin")
