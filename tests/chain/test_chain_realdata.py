"""The chain on a real recording (TI IWR1843 via DCA1000, ../shared/realdata)."""

from __future__ import annotations

import numpy as np
import pytest

from radarlab.chain.fft import range_fft
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import validate_maps

pytestmark = pytest.mark.realdata


def test_iwr1843_capture_range_peak_and_image_rejection(realdata):
    from ingest.recording import open_recording

    root = realdata / "mmwave-capture-std" / "tests"
    ds = open_recording(
        root / "pcaps" / "test_one_frame.pcap",
        config=root / "configs" / "xwr18xx_profile_2023_01_01T00_00_00_000.cfg",
        partial=True,
    )
    valid = ds["valid"].values[0]
    assert valid.any()
    one = range_fft(ds)
    prof = (np.abs(one.values[0][valid]) ** 2).mean(axis=(0, 1))
    k = int(prof.argmax())
    assert k == 59  # the README's worked-out decode: the reflector sits at bin 59
    assert 10 * np.log10(prof[k] / np.median(prof)) > 30
    two = range_fft(ds, two_sided=True)
    p2 = (np.abs(two.values[0][valid]) ** 2).mean(axis=(0, 1))
    mirror = int(np.argmin(np.abs(two.range_m.values + float(one.range_m[k]))))
    assert 10 * np.log10(p2.max() / p2[mirror]) > 25  # Q/I order right: the image is far weaker
    # 2 of 16 chirps: the chain withholds such a frame's detections (test_chain_valid_chirps);
    # opted out here to check the range decode through the whole chain
    tree = process(ds, ChainConfig(pfa=1e-3, min_valid_chirp_fraction=0.0))
    out = validate_maps(tree["maps"].to_dataset())
    det = tree["detections"].to_dataset()
    assert np.isfinite(out["noise_floor_db"].values).all()
    assert np.any(np.abs(det.range_m.values - float(one.range_m[k])) < 2 * float(one.range_m[1]))
