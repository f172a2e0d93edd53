"""TI waveform configurations: the real mmWave Studio Lua scripts and SDK profile parse to the
waveforms they state; a Studio JSON setup; missing commands named."""

from __future__ import annotations

import json

import pytest

from ingest.tiprofile import read_waveform_config
from radarlab.errors import InputError


@pytest.mark.realdata
def test_studio_lua_scripts_state_their_waveforms(realdata):
    scripts = realdata / "OpenRadar" / "scripts"
    w, opts = read_waveform_config(scripts / "1843_mmwavestudio_config.lua")
    assert w.slope_hz_per_s == pytest.approx(60.012e12)
    assert w.n_samples == 128 and w.sample_rate_hz == pytest.approx(2.5e6)
    assert w.carrier_hz == pytest.approx(77e9) and w.adc_start_s == pytest.approx(6e-6)
    assert w.pri_s == pytest.approx((100 + 62) * 1e-6) and w.chirp_duration_s == pytest.approx(62e-6)
    assert (w.n_tx, w.n_rx, w.n_chirps) == (3, 4, 3 * 128)
    assert w.frame_rate_hz == pytest.approx(1000 / 70)
    # chirps fire TX0, TX2, TX1 ("Tx1->Tx3->Tx2"); complex 1x, no IQ swap, two LVDS lanes
    assert opts == {
        "complex_mode": "complex1x",
        "rx_mask": [0, 1, 2, 3],
        "tx_order": [0, 2, 1],
        "adc_bits": 16,
        "iq_order": "IQ",
        "scheme": "two_lane",
    }
    w16, opts16 = read_waveform_config(scripts / "1642_mmwavestudio_config.lua")
    assert (w16.n_tx, w16.n_chirps, w16.adc_start_s) == (2, 256, pytest.approx(7e-6))
    assert w16.pri_s == pytest.approx(92e-6) and w16.frame_rate_hz == pytest.approx(20.0)
    assert opts16["tx_order"] == [0, 1]


@pytest.mark.realdata
def test_sdk_profile_argument_order(realdata):
    cfg = next((realdata / "mmwave-capture-std" / "tests" / "configs").glob("*.cfg"))
    w, opts = read_waveform_config(cfg)
    # profileCfg 0 77 429 7 57.14 0 0 70 1 256 5209 0 0 30: idle 429 us, ADC start 7 us,
    # ramp end 57.14 us, slope 70 MHz/us, 256 samples at 5209 ksps
    assert w.slope_hz_per_s == pytest.approx(70e12) and w.chirp_duration_s == pytest.approx(57.14e-6)
    assert w.pri_s == pytest.approx((429 + 57.14) * 1e-6) and w.adc_start_s == pytest.approx(7e-6)
    assert w.n_samples == 256 and w.sample_rate_hz == pytest.approx(5.209e6)
    assert (w.n_tx, w.n_rx, w.n_chirps, w.frame_rate_hz) == (2, 4, 32, 10.0)
    # the profile's own header states 0.044 m range resolution and ~1 m/s max velocity
    assert w.range_resolution_m == pytest.approx(0.044, abs=5e-4)
    assert w.max_velocity_mps == pytest.approx(1.0, abs=0.05)
    assert opts["iq_order"] == "QI" and opts["tx_order"] == [0, 2] and opts["complex_mode"] == "complex1x"


def test_studio_json_setup(tmp_path):
    config = {
        "mmWaveDevices": [
            {
                "devId": 0,
                "rfConfig": {
                    "rlChanCfg_t": {"rxChannelEn": "0x5", "txChannelEn": "0x3"},
                    "rlAdcOutCfg_t": {"fmt": {"b2AdcBits": 2, "b2AdcOutFmt": 2}},
                    "rlProfiles": [
                        {
                            "rlProfileCfg_t": {
                                "profileId": 0,
                                "startFreqConst_GHz": 76.5,
                                "idleTimeConst_usec": 10.0,
                                "adcStartTimeConst_usec": 5.0,
                                "rampEndTime_usec": 40.0,
                                "freqSlopeConst_MHz_usec": 29.982,
                                "txStartTime_usec": 1.0,
                                "numAdcSamples": 256,
                                "digOutSampleRate": 8000,
                            }
                        }
                    ],
                    "rlChirps": [
                        {
                            "rlChirpCfg_t": {
                                "chirpStartIdx": 0,
                                "chirpEndIdx": 0,
                                "profileId": 0,
                                "txEnable": "0x2",
                            }
                        },
                        {
                            "rlChirpCfg_t": {
                                "chirpStartIdx": 1,
                                "chirpEndIdx": 1,
                                "profileId": 0,
                                "txEnable": "0x1",
                            }
                        },
                    ],
                    "rlFrameCfg_t": {
                        "chirpStartIdx": 0,
                        "chirpEndIdx": 1,
                        "numLoops": 64,
                        "numFrames": 10,
                        "framePeriodicity_msec": 40.0,
                    },
                    "rawDataCaptureConfig": {
                        "rlDevDataFmtCfg_t": {"iqSwapSel": 1},
                        "rlDevLaneEnable_t": {"laneEn": "0xF"},
                    },
                },
            }
        ]
    }
    mm = tmp_path / "bench.mmwave.json"
    mm.write_text(json.dumps(config))
    setup = tmp_path / "bench.setup.json"
    setup.write_text(json.dumps({"configUsed": "C:\\captures\\bench.mmwave.json", "mmWaveDevice": "awr1443"}))
    for path in (mm, setup):
        w, opts = read_waveform_config(path)
        assert w.carrier_hz == pytest.approx(76.5e9) and w.slope_hz_per_s == pytest.approx(29.982e12)
        assert (w.n_samples, w.n_tx, w.n_rx, w.n_chirps) == (256, 2, 2, 128)
        assert w.sample_rate_hz == pytest.approx(8e6) and w.frame_rate_hz == pytest.approx(25.0)
        assert opts["rx_mask"] == [0, 2] and opts["tx_order"] == [1, 0]
        assert (
            opts["complex_mode"] == "complex2x" and opts["iq_order"] == "QI" and opts["scheme"] == "four_lane"
        )


def test_missing_or_broken_commands_are_named(tmp_path):
    cfg = tmp_path / "p.cfg"
    cfg.write_text("channelCfg 15 1 0\nadcCfg 2 1\nframeCfg 0 0 16 0 100 1 0\n")
    with pytest.raises(InputError, match="no profileCfg command"):
        read_waveform_config(cfg)
    cfg.write_text(
        "channelCfg 15 1 0\nadcCfg 2 1\nprofileCfg 0 77 7 6 60 0 0 30 1 256 10000 0 0 30\n"
        "chirpCfg 0 0 0 0 0 0 0 1\nframeCfg 0 1 16 0 100 1 0\n"
    )
    with pytest.raises(InputError, match=r"chirpCfg defines none for \[1\]"):
        read_waveform_config(cfg)
    cfg.write_text(
        "channelCfg 15 1 0\nadcCfg 2 1\nprofileCfg 0 77 7 6 60 0 0 30 1 256 1000 0 0 30\n"
        "chirpCfg 0 0 0 0 0 0 0 1\nframeCfg 0 0 16 0 100 1 0\n"
    )
    with pytest.raises(InputError, match="sampling .* does not fit chirp_duration_s"):
        read_waveform_config(cfg)
    lua = tmp_path / "s.lua"
    lua.write_text("ar1.ProfileConfig(0, 77, 100, 6, 60, 0, 0, 0, 0, 0, 0, 29.9, 0, 256, 10000, 0, 0, 30)\n")
    with pytest.raises(InputError, match="never calls ar1.FrameConfig"):
        read_waveform_config(lua)


@pytest.mark.parametrize(
    "platform, scheme",
    [("xWR14xx", "four_lane"), ("xWR12xx", "four_lane"), ("xWR18xx", "two_lane"), ("xWR68xx", "two_lane")],
)
def test_sdk_platform_sets_the_lvds_scheme(tmp_path, platform, scheme):
    cfg = tmp_path / "p.cfg"
    cfg.write_text(
        f"% Platform : {platform}\nchannelCfg 15 1 0\nadcCfg 2 1\n"
        "profileCfg 0 77 7 6 60 0 0 30 1 256 10000 0 0 30\nchirpCfg 0 0 0 0 0 0 0 1\n"
        "frameCfg 0 0 16 0 100 1 0\n"
    )
    assert read_waveform_config(cfg)[1]["scheme"] == scheme
