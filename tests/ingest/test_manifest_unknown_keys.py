"""The manifest refuses typos in [simulation], [analysis.chain], [analysis] (when the key set
is passed) and the DCA1000 [recording] options, and recording paths outside the session
folder unless ``allow_outside_paths = true``; every problem is reported at once."""

from __future__ import annotations

import dataclasses
import shutil
import tomllib
from pathlib import Path

import pytest

from ingest.manifest import load_session, outside_paths, parse_session, write_session
from radarlab.errors import ManifestError

ROOT = Path(__file__).resolve().parents[2]
RADAR_A = ROOT / "fixtures" / "anechoic-radar-a"


def _data() -> dict:
    return tomllib.loads((RADAR_A / "session.toml").read_text(encoding="utf-8"))


def _problems(data: dict, **kw) -> list[str]:
    with pytest.raises(ManifestError) as err:
        parse_session(data, RADAR_A / "session.toml", **kw)
    return err.value.problems


def test_typos_in_every_table_are_reported_at_once():
    data = _data()
    data["simulation"]["n_frame"] = 68
    data["recording"]["iq_ordr"] = "IQ"
    data["analysis"] = {"gatem": 1.0, "chain": {"pfaa": 1e-3}}
    problems = _problems(data, analysis_keys={"gate_m", "pfa"})
    keys = [p.split(":")[0] for p in problems]
    assert keys == ["recording.iq_ordr", "simulation.n_frame", "analysis.gatem", "analysis.chain.pfaa"]
    assert "did you mean n_frames?" in problems[1] and "placement" in problems[1]
    assert "did you mean iq_order" in problems[0]
    assert "did you mean pfa?" in problems[3] and "docs/manifest.md" in problems[3]


def test_simulation_keys_come_from_the_simulator():
    from radarlab.sim.scenes import SIMULATION_KEYS

    data = _data()
    data["simulation"] = {
        k: v for k, v in zip(SIMULATION_KEYS, (68, "field", "fixed", 20.0, [77e9, 81e9], 1, 8, 4))
    }
    assert set(data["simulation"]) == set(SIMULATION_KEYS)
    parse_session(data, RADAR_A / "session.toml")


def test_every_chain_config_field_is_accepted():
    from radarlab.chain.pipeline import ChainConfig

    data = _data()
    data["analysis"] = {"chain": {f.name: 0 for f in dataclasses.fields(ChainConfig)}}
    parse_session(data, RADAR_A / "session.toml")  # names only: values are the chain's to check


def test_analysis_keys_only_checked_when_given():
    data = _data()
    data["analysis"] = {"gatem": 1.0}
    parse_session(data, RADAR_A / "session.toml")
    from analyses.curves import AnalysisConfig

    keys = {f.name for f in dataclasses.fields(AnalysisConfig)}
    assert _problems(data, analysis_keys=keys)[0].startswith(
        "analysis.gatem: unknown key (did you mean gate_m?"
    )


def test_outside_paths_refused_unless_allowed(tmp_path):
    session = tmp_path / "s"
    session.mkdir()
    data = _data()
    data["recording"]["files"] = [str(RADAR_A / "adc_data_Raw_0.bin")]
    data["recording"]["waveform_file"] = "../profile.cfg"
    shutil.copy(RADAR_A / "profile.cfg", tmp_path / "profile.cfg")
    write_session(data, session / "session.toml")
    with pytest.raises(ManifestError) as err:
        load_session(session)
    assert [p.split(":")[0] for p in err.value.problems] == ["recording.files[0]", "recording.waveform_file"]
    assert all("allow_outside_paths = true" in p for p in err.value.problems)
    data["recording"]["allow_outside_paths"] = True
    write_session(data, session / "session.toml")
    loaded = load_session(session)
    assert outside_paths(loaded) == [RADAR_A / "adc_data_Raw_0.bin", tmp_path / "profile.cfg"]
    assert "allow_outside_paths" not in loaded.recording.options


def test_bundled_sessions_still_load():
    for manifest in sorted((ROOT / "fixtures").glob("*/session.toml")):
        assert outside_paths(load_session(manifest)) == []


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("receiver", "tx_power_dbm", 1e308),
        ("receiver", "noise_figure_db", -3.0),
        ("receiver", "rx_gain_dbi", 99.0),
    ],
)
def test_impossible_receiver_values_are_refused_before_any_arithmetic(table, key, value):
    """1e308 dBm once overflowed to inf deep in the simulator (an internal error); now the
    manifest names the key and its physical range."""
    data = _data()
    data.setdefault(table, {})[key] = value
    with pytest.raises(ManifestError, match=rf"{table}\.{key}: must lie in \["):
        parse_session(data, RADAR_A / "session.toml")
