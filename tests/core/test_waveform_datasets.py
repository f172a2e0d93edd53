"""The data model's validators name the first thing that is wrong."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from radarlab.datasets import (
    adc_dataset,
    detection_dataset,
    validate_adc,
    validate_detections,
    validate_maps,
    waveform_of,
)
from radarlab.errors import SchemaError
from radarlab.waveform import RADAR_A

WF = RADAR_A.replace(n_chirps=8, n_rx=2)


@pytest.fixture()
def adc():
    return adc_dataset(np.zeros((2, 8, 2, WF.n_samples), np.complex64), WF, active_interferers=[0, 1])


@pytest.fixture()
def det():
    return detection_dataset(
        [0, 0, 2],
        range_m=[1.0, 2.0, 3.0],
        azimuth_deg=[0.0, 1.0, 2.0],
        velocity_mps=[0.0, 0.5, -1.0],
        snr_db=[10.0, 12.0, 20.0],
        frame=[0, 1, 2],
        frame_time_s=[0.0, 0.1, 0.2],
    )


def test_valid_datasets_pass(adc, det):
    assert validate_adc(adc) is adc
    assert waveform_of(adc) == WF
    assert validate_detections(det) is det
    np.testing.assert_array_equal(det.n_detections.values, [2, 0, 1])
    np.testing.assert_allclose(det.time_s.values, [0.0, 0.0, 0.2])


def test_adc_validator_names_the_first_problem(adc):
    with pytest.raises(SchemaError, match="missing coordinate 'frame_time_s'"):
        validate_adc(adc.drop_vars("frame_time_s"))
    with pytest.raises(SchemaError, match="'adc' has dims"):
        validate_adc(adc.transpose("frame", "chirp", "sample", "channel"))
    with pytest.raises(SchemaError, match="'adc' has dtype complex128, expected complex64"):
        validate_adc(adc.assign(adc=adc.adc.astype(np.complex128)))
    bad = adc.copy()
    bad["chirp_time_s"].attrs.pop("units")
    with pytest.raises(SchemaError, match="'chirp_time_s' has no 'units'"):
        validate_adc(bad)
    bad = adc.copy()
    bad.attrs["bandwidth"] = 4.9e8
    with pytest.raises(SchemaError, match="attribute 'bandwidth' is a physical number without a unit"):
        validate_adc(bad)
    bad = adc.copy()
    del bad.attrs["pri_s"]
    with pytest.raises(SchemaError, match="missing attribute 'pri_s'"):
        validate_adc(bad)
    with pytest.raises(SchemaError, match="missing data variable 'adc'"):
        validate_adc(adc.rename(adc="iq"))
    with pytest.raises(SchemaError, match="samples per chirp"):
        adc_dataset(np.zeros((1, 8, 2, 10), np.complex64), WF)


def test_detection_validator_names_the_first_problem(det):
    with pytest.raises(SchemaError, match="missing detection variable 'snr_db'"):
        validate_detections(det.drop_vars("snr_db"))
    bad = det.copy()
    bad["range_m"].attrs["units"] = "km"
    with pytest.raises(SchemaError, match="'range_m' has units 'km', expected 'm'"):
        validate_detections(bad)
    with pytest.raises(SchemaError, match="n_detections"):
        validate_detections(det.drop_vars("n_detections"))
    with pytest.raises(SchemaError, match="detection_frame 5 is not one of the dataset's frames"):
        detection_dataset(
            [5],
            range_m=[1.0],
            azimuth_deg=[0.0],
            velocity_mps=[0.0],
            snr_db=[1.0],
            frame=[0, 1],
            frame_time_s=[0.0, 0.1],
        )


def test_map_validator_names_the_first_problem():
    rd = xr.Dataset(
        {"range_doppler": (("frame", "doppler", "range"), np.zeros((1, 4, 5), np.float32), {"units": "dB"})},
        coords={
            "range_m": ("range", np.arange(5.0), {"units": "m"}),
            "velocity_mps": ("doppler", np.arange(4.0), {"units": "m/s"}),
        },
    )
    assert validate_maps(rd) is rd
    with pytest.raises(SchemaError, match="missing coordinate 'range_m'"):
        validate_maps(rd.drop_vars("range_m"))
    with pytest.raises(SchemaError, match="'range_doppler' has dims"):
        validate_maps(rd.transpose("frame", "range", "doppler"))
    bad = rd.copy()
    bad["range_doppler"].attrs["units"] = "1"
    with pytest.raises(SchemaError, match="must be power in dB"):
        validate_maps(bad)
    with pytest.raises(SchemaError, match="no map found"):
        validate_maps(rd.rename(range_doppler="rd"))


@pytest.mark.parametrize("frames", [[3, 4, 5, 6], [3, 5, 6, 9]])
def test_detection_frame_positions_by_hand(frames):
    """Consecutive frame numbers (offset path) and gapped ones (binary search) give each
    detection its frame: per-frame counts and times by hand; a frame outside is refused."""
    det_frame = [frames[2], frames[0], frames[2], frames[3]]
    ds = detection_dataset(
        det_frame,
        range_m=[1.0, 2.0, 3.0, 4.0],
        azimuth_deg=[0.0] * 4,
        velocity_mps=[0.0] * 4,
        snr_db=[1.0] * 4,
        frame=frames,
        time_s=[0.2, 0.0, 0.2, 0.3],
    )
    assert ds["n_detections"].values.tolist() == [1, 0, 2, 1]
    ft = ds["frame_time_s"].values
    assert ft[0] == 0.0 and np.isnan(ft[1]) and ft[2] == 0.2 and ft[3] == 0.3
    for outside in (frames[0] - 1, frames[-1] + 1):
        with pytest.raises(
            SchemaError, match=f"detection_frame {outside} is not one of the dataset's frames"
        ):
            detection_dataset(
                [frames[0], outside],
                range_m=[1.0, 1.0],
                azimuth_deg=[0.0, 0.0],
                velocity_mps=[0.0, 0.0],
                snr_db=[1.0, 1.0],
                frame=frames,
                frame_time_s=[0.0, 0.1, 0.2, 0.3],
            )
