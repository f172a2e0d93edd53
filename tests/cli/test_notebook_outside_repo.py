"""The processing-chain notebook, run from a folder outside the repository, still uses the
bundled recording (found through the checkout radarlab is imported from), not a simulation."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK = ROOT / "notebooks" / "processing_chain.py"


def test_notebook_outside_the_repo_uses_the_bundled_recording(tmp_path, monkeypatch):
    if not (ROOT / "fixtures" / "anechoic-radar-a" / "session.toml").is_file():
        pytest.skip("no bundled anechoic-radar-a session in this checkout")
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.setenv("CI", "1")
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the kernel imports this checkout's radarlab
    copy = tmp_path / "processing_chain.py"
    shutil.copy(NOTEBOOK, copy)
    nb = jupytext.read(copy)
    idx = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    nb.cells.insert(idx + 1, nbformat.v4.new_code_cell("max_frames = 2\nfigure_dpi = 30"))
    nbclient.NotebookClient(
        nb, timeout=180, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    text = "\n".join(o.get("text", "") for c in nb.cells for o in c.get("outputs", []))
    assert "recording of radar A" in text and "simulating instead" not in text
