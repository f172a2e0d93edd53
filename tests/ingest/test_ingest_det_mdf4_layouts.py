"""MDF4 frame layouts read back in frame-major detection order, by known answers: every slot
value encodes its own frame and slot (``10 * frame + slot``), so the detection list that the
array and slot layouts must give is known by hand; and the physical-bounds check still drops
an impossible row (negative range) while it leaves NaN slots to the NaN count."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ingest.columns import IngestWarning
from ingest.mdf4 import open_mdf4

N_FRAMES, N_SLOTS = 7, 5
COUNT = np.array([0, 5, 1, 3, 0, 2, 4])  # used slots per frame (first ``count`` ones)
COLS = {"range_m": "range", "azimuth_deg": "az", "velocity_mps": "vel", "snr_db": "snr"}
OFFSET = {"range": 0.0, "az": 0.25, "vel": 0.5, "snr": 0.75}  # tells the quantities apart
T_S = np.arange(N_FRAMES) * 0.05


def _code() -> np.ndarray:
    """(frame, slot) values 10 * frame + slot."""
    return 10.0 * np.arange(N_FRAMES)[:, None] + np.arange(N_SLOTS)[None, :]


def _expected() -> tuple[np.ndarray, np.ndarray]:
    """(detection_frame, code) of the used slots, frame by frame, slot by slot."""
    frame = np.concatenate([np.full(c, f) for f, c in enumerate(COUNT)])
    slot = np.concatenate([np.arange(c) for c in COUNT])
    return frame, 10.0 * frame + slot


def _write(path, layout: str, *, with_count: bool, edit=None) -> None:
    from asammdf import MDF, Signal

    sigs = []
    for name, off in OFFSET.items():
        mat = _code() + off
        if not with_count:
            mat[np.arange(N_SLOTS)[None, :] >= COUNT[:, None]] = np.nan
        if edit is not None:
            edit(name, mat)
        if layout == "array":
            samples = np.zeros(N_FRAMES, dtype=[(name, "<f8", (N_SLOTS,))])
            samples[name] = mat
            sigs.append(Signal(samples, T_S, name=name, unit="m" if name == "range" else ""))
        else:
            sigs += [Signal(mat[:, k].copy(), T_S, name=f"{name}_{k}") for k in range(N_SLOTS)]
    if with_count:
        sigs.append(Signal(COUNT.astype(np.uint8), T_S, name="n_detections"))
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    mdf.save(path, overwrite=True)


@pytest.mark.parametrize("layout", ["array", "slots"])
@pytest.mark.parametrize("with_count", [True, False])
def test_frame_layouts_give_frame_major_detections(tmp_path, layout, with_count):
    path = tmp_path / f"{layout}.mf4"
    _write(path, layout, with_count=with_count)
    ds = open_mdf4([path], options={"columns": COLS})
    frame, code = _expected()
    assert ds.attrs["mdf_layout"] == layout
    np.testing.assert_array_equal(ds["detection_frame"].values, frame)
    np.testing.assert_array_equal(ds["range_m"].values, code)
    np.testing.assert_array_equal(ds["azimuth_deg"].values, code + 0.25)
    np.testing.assert_array_equal(ds["velocity_mps"].values, code + 0.5)
    np.testing.assert_array_equal(ds["snr_db"].values, code + 0.75)
    np.testing.assert_array_equal(ds["n_detections"].values, COUNT)
    np.testing.assert_array_equal(ds["frame_time_s"].values, T_S)


@pytest.mark.parametrize("layout", ["array", "slots"])
def test_negative_range_dropped_nan_left_to_nan_count(tmp_path, layout):
    def edit(name, mat):
        if name == "range":
            mat[3, 1] = -50.0  # impossible
        if name == "vel":
            mat[6, 2] = np.nan  # not impossible, counted as NaN

    path = tmp_path / f"{layout}.mf4"
    _write(path, layout, with_count=True, edit=edit)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ds = open_mdf4([path], options={"columns": COLS})
    text = " ".join(str(w.message) for w in caught if issubclass(w.category, IngestWarning))
    assert "dropped 2 of 15 rows" in text and "1 with impossible values" in text, text
    assert "range_m = -50" in text
    frame, code = _expected()
    keep = (code != 31.0) & (code != 62.0)
    np.testing.assert_array_equal(ds["range_m"].values, code[keep])
    assert ds.attrs["impossible_rows_count"] == 1 and ds.attrs["dropped_rows_count"] == 2
