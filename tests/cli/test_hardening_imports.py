"""Start-up (issues 17/18): the commands import only what they use. Checked as which modules a
fresh interpreter has loaded (deterministic), never as a timing; the numbers are in
benchmarks/bench_import.py. Plus the known answers behind the two scipy.signal calls the chain
replaced: its windows and the CFAR pair counts equal scipy's bit for bit."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]

#: heavy packages no command below needs
HEAVY = (
    "scipy.signal",
    "scipy.optimize",
    "scipy.integrate",
    "matplotlib",
    "rerun",
    "distributed",
    "asammdf",
    "rosbags",
)


def _loaded_after(code: str) -> set[str]:
    """The HEAVY (and h5py) modules loaded after running ``code`` in a fresh interpreter."""
    probe = (
        f"{code}\nimport json, sys\nprint(json.dumps([m for m in {[*HEAVY, 'h5py']!r} if m in sys.modules]))"
    )
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.run(
        [sys.executable, "-c", probe], cwd=REPO, env=env, capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return set(json.loads(proc.stdout.strip().splitlines()[-1]))


def test_the_chain_imports_no_scipy_signal():
    assert _loaded_after("import radarlab.chain, radarlab.chain.pipeline, radarlab.chain.cfar") == set()


def test_help_and_info_import_nothing_heavy():
    code = (
        "import contextlib, io\nfrom radarlab.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    assert main(['--help']) == 0\n"
        "    assert main(['info', 'fixtures/field-radar-a']) == 0\n"
    )
    assert _loaded_after(code) == set()


def test_ingest_does_not_import_distributed(tmp_path):
    out = tmp_path / "b.nc"
    code = (
        "import contextlib, io\nfrom radarlab.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        f"    assert main(['ingest', 'fixtures/field-radar-a', '-o', {str(out)!r}]) == 0\n"
    )
    loaded = _loaded_after(code)
    assert "distributed" not in loaded and "scipy.signal" not in loaded, loaded
    from radarlab.io import read_netcdf

    with read_netcdf(out) as ds:
        assert ds["adc"].shape[0] > 0


@pytest.mark.parametrize("name", ["hann", "hamming", "blackman"])
def test_windows_equal_scipy_bit_for_bit(name):
    import scipy.signal.windows as sw

    from radarlab.chain.windows import get_window

    for n in range(1, 1100):
        ref = getattr(sw, name)(n, sym=False).astype(np.float32)
        assert np.array_equal(get_window(name, n), ref), n


def test_chebyshev_window_still_from_scipy():
    import scipy.signal.windows as sw

    from radarlab.chain.windows import get_window

    assert np.array_equal(
        get_window("chebyshev", 64, sidelobe_db=60.0), sw.chebwin(64, at=60.0).astype(np.float32)
    )


def test_hann_known_values():
    from radarlab.chain.windows import get_window

    # periodic Hann of 4: 0.5 - 0.5 cos(2 pi n / 4) = 0, 0.5, 1, 0.5
    assert np.allclose(get_window("hann", 4), [0.0, 0.5, 1.0, 0.5], atol=1e-7)


def test_cfar_pair_counts_equal_scipy_correlate():
    import scipy.signal

    from radarlab.chain.cfar import _pair_counts

    for g, t in ((0, 1), (1, 2), (2, 8), (4, 16), (3, 24)):
        for g2, t2 in ((0, 1), (1, 3), (2, 8)):
            mask = np.ones([2 * (g + t) + 1, 2 * (g2 + t2) + 1])
            mask[t : t + 2 * g + 1, t2 : t2 + 2 * g2 + 1] = 0
            ref = np.rint(scipy.signal.correlate(mask, mask, mode="full", method="direct"))
            assert np.array_equal(_pair_counts(mask), ref), (g, t, g2, t2)
    # by hand: 1-D mask 1 0 1 (guard 0... a gap of one): pairs at lags -2..2 are 1 0 2 0 1
    assert np.array_equal(_pair_counts(np.array([1.0, 0.0, 1.0])), [1, 0, 2, 0, 1])
