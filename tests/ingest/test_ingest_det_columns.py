"""The shared rules of :mod:`ingest.columns`, exercised through small CSV logs: units, derived
geometry, NaN/empty rows, missing columns, unknown units and options, time order, frame recovery."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ingest.columns import (
    UNKNOWN_FRAME,
    ColumnTable,
    IngestWarning,
    detections_from_table,
    parse_options,
    parse_unit,
)
from ingest.csvlog import open_csv
from radarlab.errors import InputError
from radarlab.waveform import RADAR_A

HEADER = "frame,t,range,az,vel,snr"
COLS = {"range_m": "range", "azimuth_deg": "az", "velocity_mps": "vel", "snr_db": "snr", "time_s": "t"}


def _csv(tmp_path: Path, lines: list[str], header: str = HEADER, name: str = "log.csv") -> Path:
    path = tmp_path / name
    path.write_text("\n".join([header, *lines]) + "\n")
    return path


# ---------------------------------------------------------------------------------------- units


@pytest.mark.parametrize(
    "name,unit,value,expected",
    [
        ("range_m", "km", 0.02, 20.0),
        ("range_m", "mm", 1500.0, 1.5),
        ("azimuth_deg", "rad", math.pi / 6, 30.0),
        ("azimuth_deg", "Degrees", 12.0, 12.0),
        ("velocity_mps", "km/h", 36.0, 10.0),
        ("snr_db", "linear", 1000.0, 30.0),
        ("snr_db", "amplitude", 100.0, 40.0),
        ("snr_db", "dB", 7.0, 7.0),
        ("rcs_dbsm", "m2", 10.0, 10.0),
        ("time_s", "ms", 250.0, 0.25),
    ],
)
def test_unit_conversions_known_answers(name, unit, value, expected):
    u = parse_unit(name, unit)
    assert u.apply(np.array([value]), what=name, path=None)[0] == pytest.approx(expected, rel=1e-12)


def test_unknown_unit_is_named_with_the_accepted_ones():
    with pytest.raises(
        InputError, match=r"unit 'furlong' of range_m .* not understood; for a length use one of: 'm'"
    ):
        parse_options({"units": {"range_m": "furlong"}})
    with pytest.raises(InputError, match=r"unit 'm/s' of snr_db"):
        parse_options({"units": {"snr_db": "m/s"}})


def test_unit_declared_by_the_file_must_be_understood(tmp_path):
    table = ColumnTable(
        {"range": np.ones(2), "az": np.zeros(2), "vel": np.zeros(2), "snr": np.ones(2), "frame": np.zeros(2)},
        units={"az": "grad"},
    )
    with pytest.raises(InputError, match="unit 'grad' of azimuth_deg \\(declared by the file for 'az'\\)"):
        detections_from_table(
            table, parse_options({"columns": COLS | {"time_s": "frame"}}), paths=[tmp_path], format="test"
        )


def test_negative_linear_snr_is_an_error(tmp_path):
    path = _csv(tmp_path, ["0,0,10,0,0,-3"])
    with pytest.raises(InputError, match="linear power .*negative values"):
        open_csv([path], options={"columns": COLS, "units": {"snr_db": "linear"}})


# ------------------------------------------------------------------------------------- geometry


def test_range_azimuth_elevation_from_xyz(tmp_path):
    path = _csv(
        tmp_path, ["0,0,3,4,12,1,10", "1,0.1,1,-1,0,2,11"], header="frame,t,x,y,z,velocity_mps,snr_db"
    )
    ds = open_csv([path], options={"columns": {"x_m": "x", "y_m": "y", "z_m": "z", "time_s": "t"}})
    np.testing.assert_allclose(ds["range_m"], [13.0, math.sqrt(2)])
    np.testing.assert_allclose(ds["azimuth_deg"], [math.degrees(math.atan2(4, 3)), -45.0])
    np.testing.assert_allclose(ds["elevation_deg"], [math.degrees(math.atan2(12, 5)), 0.0])
    assert ds.attrs["derived_columns"] == ["range_m", "azimuth_deg", "elevation_deg"]


def test_xyz_from_range_azimuth_elevation(tmp_path):
    path = _csv(
        tmp_path, ["0,0,10,30,60,0,5"], header="frame,t,range_m,azimuth_deg,elevation_deg,velocity_mps,snr_db"
    )
    ds = open_csv([path], options={"time_column": "t"})
    ground = 10 * math.cos(math.radians(60))
    np.testing.assert_allclose(
        [ds["x_m"][0], ds["y_m"][0], ds["z_m"][0]],
        [
            ground * math.cos(math.radians(30)),
            ground * math.sin(math.radians(30)),
            10 * math.sin(math.radians(60)),
        ],
    )
    assert ds.attrs["derived_columns"] == ["x_m", "y_m", "z_m"]


# ------------------------------------------------------------------------------ rows and columns


def test_nan_and_empty_rows_dropped_with_a_count(tmp_path):
    path = _csv(tmp_path, ["0,0,10,0,0,20", ",,,,,", "", "1,0.1,11,0,,21", "1,0.1,12,0,0,22"])
    with pytest.warns(
        IngestWarning,
        match=r"dropped 3 of 5 rows .*\(2 entirely empty; NaN per column: "
        r"detection_frame 2, time_s 2, range_m 2, azimuth_deg 2, velocity_mps 3",
    ):
        ds = open_csv([path], options={"columns": COLS})
    np.testing.assert_array_equal(ds["range_m"], [10, 12])
    np.testing.assert_array_equal(ds["n_detections"], [1, 1])  # frame 1 kept its surviving detection
    assert ds.attrs["dropped_rows_count"] == 3


def test_missing_columns_named_with_the_existing_ones(tmp_path):
    path = _csv(tmp_path, ["0,0,1,2"], header="frame,t,distance,angle")
    with pytest.raises(InputError) as err:
        open_csv([path], options={"columns": {"range_m": "range", "time_s": "t"}})
    msg = str(err.value)
    assert "range_m (mapped to 'range')" in msg and "velocity_mps (looked for 'velocity_mps')" in msg
    assert "snr_db" in msg and "The file has: 'frame', 't', 'distance', 'angle'" in msg
    assert "azimuth_deg (looked for 'azimuth_deg'; or give x_m and y_m)" in msg


def test_absent_columns_are_filled_and_stated(tmp_path):
    path = _csv(tmp_path, ["0,0,10,1"], header="frame,t,range_m,azimuth_deg")
    ds = open_csv([path], options={"time_column": "t", "absent": ["velocity_mps", "snr_db"]})
    assert np.isnan(ds["snr_db"][0]) and ds.attrs["absent_columns"] == ["velocity_mps", "snr_db"]


def test_non_numeric_cell_is_named(tmp_path):
    path = _csv(tmp_path, ["0,0,10,0,0,20", "1,0.1,ten,0,0,20"])
    with pytest.raises(InputError, match=r"column 'range' \(range_m\) is not numeric: row 1 holds 'ten'"):
        open_csv([path], options={"columns": COLS})


def test_unknown_options_and_names_listed(tmp_path):
    path = _csv(tmp_path, ["0,0,10,0,0,20"])
    with pytest.raises(
        InputError,
        match=r"unknown option\(s\) colums, framegap for this detection log; known options: .*columns.*delimiter",
    ):
        open_csv([path], options={"colums": {}, "framegap": 1})
    with pytest.raises(InputError, match="columns names unknown dataset name\\(s\\) rng"):
        open_csv([path], options={"columns": {"rng": "range"}})
    with pytest.raises(InputError, match="frame_column and frame_gap_s each delimit frames"):
        open_csv([path], options={"frame_column": "frame", "frame_gap_s": 0.01})
    with pytest.raises(InputError, match="frame_gap_s must be a positive number"):
        open_csv([path], options={"frame_gap_s": -1})


# ---------------------------------------------------------------------------------- time order


def test_time_going_backwards_is_an_error_unless_sorted(tmp_path):
    path = _csv(tmp_path, ["0,0.0,10,0,0,20", "1,0.2,11,0,0,21", "1,0.1,12,0,0,22", "2,0.3,13,0,0,23"])
    with pytest.raises(InputError, match=r"time goes backwards at row 2 \(0.1 after 0.2\).*sort = true"):
        open_csv([path], options={"columns": COLS})
    ds = open_csv([path], options={"columns": COLS, "sort": True})
    np.testing.assert_array_equal(ds["range_m"], [10, 12, 11, 13])
    np.testing.assert_allclose(ds["frame_time_s"], [0.0, 0.1, 0.3])


def test_frame_numbers_going_backwards_is_an_error(tmp_path):
    path = _csv(tmp_path, ["1,0,10,0,0,20", "0,0,11,0,0,21"])
    with pytest.raises(InputError, match="frame number goes backwards at row 1"):
        open_csv([path], options={"columns": COLS})


# ------------------------------------------------------------------------------ frame recovery


def test_frames_from_timestamp_gaps(tmp_path):
    lines = ["0,0.000,1,0,0,1", "0,0.002,2,0,0,1", "0,0.100,3,0,0,1", "0,0.101,4,0,0,1", "0,0.300,5,0,0,1"]
    ds = open_csv([_csv(tmp_path, lines)], options={"columns": COLS, "frame_gap_s": 0.05})
    np.testing.assert_array_equal(ds["detection_frame"], [0, 0, 1, 1, 2])
    np.testing.assert_allclose(ds["frame_time_s"], [0.0, 0.1, 0.3])
    assert ds.attrs["frame_recovery"] == "gap"


def test_frames_per_distinct_timestamp_only_when_asked(tmp_path):
    lines = ["0,0.0,1,0,0,1", "0,0.0,2,0,0,1", "0,0.5,3,0,0,1"]
    path = _csv(tmp_path, lines, header="x,t,range,az,vel,snr")
    ds = open_csv([path], options={"columns": COLS, "frames": "timestamp"})
    np.testing.assert_array_equal(ds["detection_frame"], [0, 0, 1])
    with pytest.warns(IngestWarning, match="frames are unknown"):
        unknown = open_csv([path], options={"columns": COLS})
    assert unknown.attrs["frame_recovery"] == "unknown"
    np.testing.assert_array_equal(unknown["frame"], [UNKNOWN_FRAME])
    np.testing.assert_array_equal(unknown["detection_frame"], [UNKNOWN_FRAME] * 3)
    assert np.isnan(unknown["frame_time_s"][0])
    np.testing.assert_allclose(unknown["time_s"], [0.0, 0.0, 0.5])  # per-detection times are kept


def test_frames_unknown_when_stated_has_no_warning(tmp_path, recwarn):
    path = _csv(tmp_path, ["0,0.0,1,0,0,1"], header="x,t,range,az,vel,snr")
    ds = open_csv([path], options={"columns": COLS, "frames": "unknown"})
    assert ds.attrs["frame_recovery"] == "unknown"
    assert not [w for w in recwarn if issubclass(w.category, IngestWarning)]


def test_frame_gap_needs_time(tmp_path):
    path = _csv(tmp_path, ["1,10,0,0,20"], header="frame,range,az,vel,snr")
    with pytest.raises(InputError, match="frame_gap_s needs a time column"):
        open_csv(
            [path], options={"columns": {k: v for k, v in COLS.items() if k != "time_s"}, "frame_gap_s": 0.1}
        )


def test_no_time_stamps_frame_rate_or_unknown(tmp_path):
    path = _csv(tmp_path, ["0,10,0,0,20", "2,11,0,0,20"], header="frame,range,az,vel,snr")
    cols = {k: v for k, v in COLS.items() if k != "time_s"}
    ds = open_csv([path], options={"columns": cols, "frame_rate_hz": 20.0})
    np.testing.assert_allclose(ds["frame_time_s"], [0.0, 0.1])
    np.testing.assert_allclose(ds["time_s"], [0.0, 0.1])
    ds_w = open_csv([path], options={"columns": cols}, waveform=RADAR_A)
    np.testing.assert_allclose(ds_w["frame_time_s"], [0.0, 2 / RADAR_A.frame_rate_hz])
    assert ds_w.attrs["carrier_hz"] == RADAR_A.carrier_hz
    ds_n = open_csv([path], options={"columns": cols})
    assert np.isnan(ds_n["frame_time_s"]).all() and ds_n.attrs["time_source"].startswith("unknown")


def test_non_integer_frame_numbers(tmp_path):
    path = _csv(tmp_path, ["0.5,0,10,0,0,20"])
    with pytest.raises(InputError, match="non-integer frame number 0.5 at row 0"):
        open_csv([path], options={"columns": COLS})


def test_datetime_time_column_and_time_origin(tmp_path):
    path = _csv(tmp_path, ["0,2026-12-13T10:00:00.000Z,10,0,0,20", "1,2026-12-13T10:00:00.250Z,11,0,0,20"])
    ds = open_csv([path], options={"columns": COLS, "units": {"time_s": "datetime"}, "time_origin": "first"})
    np.testing.assert_allclose(ds["frame_time_s"], [0.0, 0.25], atol=1e-6)
    epoch = np.datetime64("2026-12-13T10:00:00", "s").astype(np.int64)
    assert ds.attrs["time_origin_s"] == pytest.approx(float(epoch))


def test_whitespace_delimiter_comment_and_radar(tmp_path):
    path = tmp_path / "log.txt"
    path.write_text("# bench log\nframe t range az vel snr\n0 0.0 10 0 0 20\n1 0.1 11 0 0 21 # last\n")
    ds = open_csv([path], options={"columns": COLS, "delimiter": "whitespace", "comment": "#", "radar": "C"})
    np.testing.assert_array_equal(ds["range_m"], [10, 11])
    assert ds.attrs["radar"] == "C"


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        open_csv([tmp_path / "nope.csv"])


def test_container_frames_time_backwards_and_sort(tmp_path):
    """Frames delimited by the container (ROS messages, MDF samples): their times must not go
    backwards; sort = true reorders the frames by time and numbers them again from 0."""
    table = ColumnTable(
        {
            "range_m": np.array([1.0, 2.0, 3.0]),
            "azimuth_deg": np.zeros(3),
            "velocity_mps": np.zeros(3),
            "snr_db": np.array([10.0, 20.0, 30.0]),
        },
        row_frame=np.array([0, 1, 1]),
        frame_time_s=np.array([0.2, 0.1, 0.3]),
        n_frames=3,
    )
    with pytest.raises(
        InputError, match=r"frame time goes backwards at frame \(message / sample / element\) 1"
    ):
        detections_from_table(table, parse_options({}), paths=[tmp_path], format="test")
    ds = detections_from_table(table, parse_options({"sort": True}), paths=[tmp_path], format="test")
    np.testing.assert_allclose(ds["frame_time_s"], [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(ds["n_detections"], [2, 1, 0])  # the empty third frame is kept
    np.testing.assert_array_equal(ds["range_m"], [2.0, 3.0, 1.0])
    np.testing.assert_allclose(ds["time_s"], [0.1, 0.1, 0.2])
    with pytest.raises(InputError, match="delimits its frames itself"):
        detections_from_table(table, parse_options({"frame_gap_s": 0.1}), paths=[tmp_path], format="test")
