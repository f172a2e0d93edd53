"""``radarlab compare`` keeps its memory bounded as the capture grows: a bundled ADC session
tiled 4x (each step's frames repeated, so every step's mean is unchanged) goes through under a
hard data limit, with no more private memory than the original length."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
from _limits import run_cli_limited

ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT / "fixtures" / "anechoic-radar-a"
#: a hard backstop on the child's data segment (virtual: malloc's per-thread arenas count too);
#: what is asserted is the peak private resident memory
LIMIT_BYTES = 1024 * 2**20
#: chain blocks of this many frames in both captures, so that both stream (the default block,
#: 64 MiB of cube, holds about 1000 of these small frames: more than the original has)
BLOCK_FRAMES = 100


def tiled_session(src: Path, dest: Path, times: int) -> Path:
    """A copy of the ADC session ``src`` whose every activation step holds its frames
    ``times`` times over (a DCA1000 capture without lost packets, its profile and manifest
    scaled to match, the chain in blocks of ``BLOCK_FRAMES``): the same per-step curves,
    ``times`` times the frames."""
    from ingest.dca1000_writer import write_dca1000
    from ingest.manifest import load_session
    from ingest.recording import open_session

    ds = open_session(load_session(src))
    act = ds["active_interferers"].values
    edges = np.r_[0, np.flatnonzero(act[1:] != act[:-1]) + 1, act.size]
    order = np.concatenate([np.tile(np.arange(a, b), times) for a, b in zip(edges[:-1], edges[1:])])
    adc = ds["adc"].transpose("frame", "chirp", "channel", "sample").values
    dest.mkdir(parents=True)
    write_dca1000(dest / "adc_data_Raw_0.bin", adc[order], quantize=True, scheme="two_lane", iq_order="IQ")
    n = act.size
    cfg = (src / "profile.cfg").read_text()
    (dest / "profile.cfg").write_text(re.sub(rf"(frameCfg \d+ \d+ \d+) {n} ", rf"\g<1> {n * times} ", cfg))
    toml = (src / "session.toml").read_text()
    scale = lambda m: f"{m.group(1)}{int(m.group(2)) * times}"  # noqa: E731
    toml = re.sub(r"(\nn_frames = )(\d+)", scale, toml)
    toml = re.sub(r"(start_frame = )(\d+)", scale, toml)
    assert "[analysis" not in toml  # the table added below is the manifest's only one
    (dest / "session.toml").write_text(toml + f"\n[analysis.chain]\nblock_frames = {BLOCK_FRAMES}\n")
    return dest


def _compare_limited(session: Path, out: Path, cache: Path) -> int:
    """Peak private memory (bytes) of ``radarlab compare`` on ``session`` in a child under a
    1 GiB data limit (a small twin: the measured side is what grows with the capture)."""
    args = ["compare", str(session), "-o", str(out), "--cache-dir", str(cache), "--twin-frames-per-step", "8"]
    return run_cli_limited(args, LIMIT_BYTES)[0]


def test_compare_keeps_memory_flat_as_the_capture_grows_4x(tmp_path):
    one = tiled_session(SOURCE, tmp_path / "x1", 1)
    four = tiled_session(SOURCE, tmp_path / "x4", 4)
    rss_one = _compare_limited(one, tmp_path / "out1", tmp_path / "cache")
    rss_four = _compare_limited(four, tmp_path / "out4", tmp_path / "cache")
    m1 = json.loads((tmp_path / "out1" / "metrics.json").read_text())["measured"]
    m4 = json.loads((tmp_path / "out4" / "metrics.json").read_text())["measured"]
    assert [4 * n for n in m1["n_frames"]] == m4["n_frames"]
    # each step's frames repeated 4x: the same power-averaged rise in every step
    np.testing.assert_allclose(m4["noise_rise_db"], m1["noise_rise_db"], atol=1e-6)
    assert rss_four < 500 * 2**20
    assert rss_four - rss_one < 60 * 2**20  # 4x the capture: no more memory
