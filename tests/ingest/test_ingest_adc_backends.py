"""``xr.open_dataset(path, engine="radarlab_<format>")`` through the installed entry points:
lazy data, dask with chunks=, engine guessed from the file, sessions."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr
from _adc_waveforms import SMALL_MIMO

from ingest.backends import Dca1000Backend, MmwcasBackend, PcapBackend, SessionBackend
from ingest.dca1000_writer import write_dca1000, write_mmwcas, write_pcap

WF = SMALL_MIMO


@pytest.fixture()
def cube(rng):
    shape = (4, 4, 8, 64)
    return (rng.integers(-3000, 3000, shape) + 1j * rng.integers(-3000, 3000, shape)).astype(np.complex64)


def test_entry_points_are_installed():
    engines = xr.backends.list_engines()
    for name in (
        "radarlab_dca1000",
        "radarlab_pcap",
        "radarlab_mmwcas",
        "radarlab_npy",
        "radarlab_csv",
        "radarlab_mdf4",
        "radarlab_rosbag",
        "radarlab_mat",
        "radarlab_h5table",
        "radarlab_session",
    ):
        assert name in engines, f"{name} missing: run pip install -e ."


def test_dca1000_engine_lazy_and_chunked(tmp_path, cube):
    (path,) = write_dca1000(tmp_path / "adc_data.bin", cube, n_tx=2, scheme="iq_pairs")
    kw = {"waveform": WF, "options": {"layout": {"scheme": "iq_pairs"}}}
    ds = xr.open_dataset(path, engine="radarlab_dca1000", **kw)
    np.testing.assert_array_equal(ds["adc"].isel(frame=2, channel=5).values, cube[2, :, 5])
    chunked = xr.open_dataset(path, engine="radarlab_dca1000", chunks={"frame": 1}, **kw)
    assert chunked["adc"].chunks[0] == (1, 1, 1, 1)
    np.testing.assert_array_equal(chunked["adc"].values, cube)
    guessed = xr.open_dataset(path, **kw)  # engine guessed from the .bin name
    assert guessed.attrs["format"] == "dca1000"
    dropped = xr.open_dataset(path, engine="radarlab_dca1000", drop_variables="adc", **kw)
    assert "adc" not in dropped


def test_pcap_mmwcas_and_session_engines(tmp_path, cube):
    pcap = write_pcap(tmp_path / "cap.pcap", cube, n_tx=2)
    ds = xr.open_dataset(pcap, engine="radarlab_pcap", waveform=WF)
    np.testing.assert_array_equal(ds["adc"].values, cube)
    cas = np.zeros((2, 4, 48, 32), np.complex64)
    cas[1, 2, 7, 3] = 5 - 2j
    write_mmwcas(tmp_path / "cas", cas, n_tx=3)
    wf = WF.replace(n_samples=32, n_chirps=12, n_tx=3, n_rx=16)
    ds = xr.open_dataset(tmp_path / "cas" / "master_0000_data.bin", engine="radarlab_mmwcas", waveform=wf)
    assert ds["adc"].values[1, 2, 7, 3] == 5 - 2j
    folder = tmp_path / "bench"
    folder.mkdir()
    write_dca1000(folder / "adc_data.bin", cube, n_tx=2)
    wf_lines = "\n".join(f"{k} = {v!r}" for k, v in WF.to_attrs().items() if k != "complex_if")
    (folder / "session.toml").write_text(
        f'name = "b"\nenvironment = "field"\n[recording]\nformat = "dca1000"\n'
        f'files = ["adc_data.bin"]\n[waveform]\n{wf_lines}\n'
    )
    ds = xr.open_dataset(folder, engine="radarlab_session")
    np.testing.assert_array_equal(ds["adc"].values, cube)


def test_guess_can_open():
    assert Dca1000Backend().guess_can_open("x/adc_data_Raw_0.bin")
    assert not Dca1000Backend().guess_can_open("x/master_0000_data.bin")
    assert MmwcasBackend().guess_can_open("x/slave2_0000_data.bin")
    assert PcapBackend().guess_can_open("cap.pcapng") and not PcapBackend().guess_can_open("cap.bin")
    assert SessionBackend().guess_can_open("a/session.toml")


def test_lazy_arrays_pickle_small_for_dask_workers(tmp_path, cube):
    import pickle

    from ingest.dca1000 import open_dca1000

    big = np.zeros((64, 4, 8, 64), np.complex64)
    big[:4] = cube
    (path,) = write_dca1000(tmp_path / "adc_data.bin", big, n_tx=2)
    ds = open_dca1000([path], waveform=WF)
    ds["adc"].isel(frame=0).values  # noqa: B018 - opens the file handle
    blob = pickle.dumps(ds["adc"].variable._data)
    assert len(blob) < 20_000 < path.stat().st_size
    np.testing.assert_array_equal(np.asarray(pickle.loads(blob))[1:3], cube[1:3])
