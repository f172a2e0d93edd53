"""Every example manifest in docs/manifest.md parses with ``load_session`` (written beside
stand-in files), and the reference names every key the manifest parser knows."""

from __future__ import annotations

import dataclasses
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ingest.manifest import load_session

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "manifest.md"


def _examples() -> dict[str, str]:
    text = DOC.read_text(encoding="utf-8")
    return dict(re.findall(r"<!-- example: ([\w-]+) -->\n```toml\n(.*?)```", text, flags=re.S))


def test_one_example_per_radar_kind():
    assert set(_examples()) == {"radar-a", "radar-b", "cube"}


@pytest.mark.parametrize("kind", ["radar-a", "radar-b", "cube"])
def test_example_parses(kind, tmp_path):
    text = _examples()[kind]
    data = tomllib.loads(text)
    for name in data["recording"]["files"] + [data["recording"].get("waveform_file")]:
        if name is None:
            continue
        if name.endswith(".npy"):
            np.save(tmp_path / name, np.zeros((128, 8, 128), np.complex64))
        else:
            src = next(p for p in sorted((ROOT / "fixtures").glob(f"*/{name}")))
            shutil.copy(src, tmp_path / name)
    (tmp_path / "session.toml").write_text(text, encoding="utf-8")
    session = load_session(tmp_path)
    assert session.activation and session.recording is not None
    if kind == "radar-b":
        from ingest.recording import open_session

        assert "detection" in open_session(session).dims


def test_reference_names_every_key():
    from analyses.curves import AnalysisConfig
    from ingest.adclayout import LAYOUT_KEYS
    from radarlab.chain.pipeline import ChainConfig
    from radarlab.sim.scenes import SIMULATION_KEYS
    from radarlab.waveform import WAVEFORM_KEYS

    text = DOC.read_text(encoding="utf-8")
    keys = [
        *SIMULATION_KEYS,
        *WAVEFORM_KEYS,
        *LAYOUT_KEYS,
        *(f.name for f in dataclasses.fields(ChainConfig)),
        *(f.name for f in dataclasses.fields(AnalysisConfig)),
        "allow_outside_paths",
    ]
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, f"docs/manifest.md does not name {missing}"
