"""Configuration and data that disagree are refused with the fix, and ``radarlab init`` then
``radarlab validate`` on each real recording of ../shared/realdata give a session that
``info``, ``process`` (ADC recordings) and ``view --rrd`` accept."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from radarlab.cli import main
from radarlab.errors import InputError

CAP = 300
PCAP = "mmwave-capture-std/tests/pcaps/test_one_frame.pcap"
PROFILE = "mmwave-capture-std/tests/configs/xwr18xx_profile_2023_01_01T00_00_00_000.cfg"
LUA_1843 = "OpenRadar/scripts/1843_mmwavestudio_config.lua"
LUA_1642 = "OpenRadar/scripts/1642_mmwavestudio_config.lua"
CUBE = "OpenRadar/assets/doppler_example_1.npy"
BAG = "rio/demo_datasets/ekf_rio/ti_mmwave_rospkg_demo.bag"
#: OpenRadar's stated parameters of simple_frame_1.npy (128 chirps x 128 samples, one channel)
STATED = """[waveform]
carrier_hz = 77.4201e9
slope_hz_per_s = 60e12
sample_rate_hz = 2.5e6
n_samples = 128
chirp_duration_s = 62e-6
pri_s = 92e-6
n_chirps = 128
frame_rate_hz = 10.0
n_rx = 1
n_tx = 1
"""


@pytest.mark.realdata
def test_disagreeing_config_is_refused_with_the_fix(realdata):
    from ingest.recording import open_recording

    with pytest.raises(InputError) as err:
        open_recording(realdata / CUBE, config=realdata / LUA_1843)
    text = str(err.value)
    assert "384 chirps = 128 loops x 3 TX, 4 RX" in text and "128 chirps x 8 channels" in text
    assert "n_chirps = 256, n_tx = 2, n_rx = 4" in text and len(text) < CAP
    ds = open_recording(realdata / CUBE, config=realdata / LUA_1642)  # the fix works
    assert ds.attrs["n_rx"] == 4 and ds.attrs["n_tx"] == 2 and ds.attrs["radar"] == "IWR1843"


def test_disagreeing_waveform_table_is_refused(tmp_path):
    from ingest.recording import open_recording
    from radarlab.waveform import Waveform

    np.save(tmp_path / "cube.npy", np.zeros((128, 8, 128), np.complex64))
    wf = Waveform(77e9, 60e12, 2.5e6, 128, 62e-6, 92e-6, 384, 10.0, 4, 3)
    with pytest.raises(InputError, match="n_chirps = 256, n_tx = 2, n_rx = 4"):
        open_recording(tmp_path / "cube.npy", waveform=wf)
    ok = open_recording(tmp_path / "cube.npy", waveform=wf.replace(n_chirps=256, n_tx=2))
    assert ok.sizes["channel"] == 8 and ok.attrs["radar"] == "unknown"


def _cases(realdata: Path, tmp_path: Path) -> list[tuple[str, list[str], bool]]:
    stated = tmp_path / "simple_frame_1_stated.toml"
    stated.write_text(STATED)
    return [
        ("pcap", [str(realdata / PCAP), "--config", str(realdata / PROFILE), "--partial"], True),
        ("cube", [str(realdata / CUBE), "--config", str(realdata / LUA_1642)], True),
        ("frame", [str(realdata / "OpenRadar/assets/simple_frame_1.npy"), "--config", str(stated)], True),
        ("bag", [str(realdata / BAG)], False),
    ]


@pytest.mark.realdata
@pytest.mark.parametrize("case", ["pcap", "cube", "frame", "bag"])
def test_init_validate_info_process_view_on_real_recordings(realdata, tmp_path, capsys, case):
    name, args, adc = next(c for c in _cases(realdata, tmp_path) if c[0] == case)
    session = tmp_path / name
    assert main(["init", *args, "-o", str(session)]) == 0, capsys.readouterr().err
    assert main(["validate", str(session)]) == 0, capsys.readouterr().err
    assert main(["info", str(session)]) == 0, capsys.readouterr().err
    if adc:
        assert main(["process", str(session), "-o", str(tmp_path / "p.nc")]) == 0, capsys.readouterr().err
    else:  # the chain needs IF samples: a detection log is refused in one line saying so
        assert main(["process", str(session), "-o", str(tmp_path / "p.nc")]) == 1
        err = capsys.readouterr().err
        assert "not ADC samples" in err and len(err.splitlines()) == 1
    rc = main(["view", str(session), "--rrd", str(tmp_path / "v.rrd"), "--max-frames", "2"])
    assert rc == 0, capsys.readouterr().err
    assert (tmp_path / "v.rrd").stat().st_size > 0
    for line in capsys.readouterr().err.splitlines():
        assert not line.startswith("Error") and len(line) <= CAP
