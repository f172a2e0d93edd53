"""The processing-chain notebook runs clean, headless (jupytext + nbclient), kept small."""

from __future__ import annotations

from pathlib import Path

import pytest

jupytext = pytest.importorskip("jupytext")
nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "processing_chain.py"


def run_notebook(path: Path, params: dict, timeout_s: int = 120):
    nb = jupytext.read(path)
    idx = next(i for i, c in enumerate(nb.cells) if "parameters" in c.metadata.get("tags", []))
    nb.cells.insert(idx + 1, nbformat.v4.new_code_cell("\n".join(f"{k} = {v!r}" for k, v in params.items())))
    nbclient.NotebookClient(
        nb, timeout=timeout_s, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
    ).execute()
    return nb


def _text(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            out.append(o.get("text", "") or "".join(o.get("data", {}).get("text/plain", "")))
    return "\n".join(out)


def test_notebook_runs_headless(monkeypatch):
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel inherits it; Agg would hide the figures
    monkeypatch.setenv("CI", "1")  # rerun analytics off
    # the bundled anechoic session (12 frames of 16 chirps) where present; else the simulated
    # fallback, 4 frames of 128 chirps with interferers on in frames 2-3 (seed 1 hits both)
    bundled = (NOTEBOOK.parents[1] / "fixtures" / "anechoic-radar-a" / "session.toml").is_file()
    nb = run_notebook(
        NOTEBOOK,
        {"session": "auto", "n_frames": 4, "n_chirps": 128, "seed": 1, "max_frames": 2, "figure_dpi": 40},
    )
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    pngs = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(pngs) >= 6  # three stage pairs, the six maps, the noise floor, the top view
    text = _text(nb)
    # the steps by hand (range_fft, doppler_fft, integration) give the chain's maps
    for line in (
        "range FFT by hand vs chain's range profile",
        "Doppler FFT by hand vs chain's range–Doppler map",
    ):
        diff_db = float(text.split(line + ": max difference ")[1].split(" dB")[0])
        assert diff_db < 0.05
    assert ("recording of radar A" if bundled else "simulation of radar A") in text
    rise = float(text.split("; rise ")[1].split(" dB")[0])
    assert rise > 3.0
    hit_chirps = text.split("chirps with more than 3 dB of added energy: ")[1].splitlines()[0]
    assert hit_chirps != "[]"
