"""``radarlab simulate anechoic`` with its defaults against the paper (Radar A in the chamber:
2.5 / 5 / 8 dB at 5 / 15 / 30 active), with the one parameter set of ``docs/physics.md`` and
no per-case fitting: every step within 2.5 dB of the paper, rising with the number of
interferers, with its standard error printed.

The preset's defaults (96 hardware realisations x 4 full frames per step) are what the command
runs; the Monte Carlo error is the spread of the realisations' rises over sqrt(96)."""

from __future__ import annotations

import re

from click.testing import CliRunner

PAPER_DB = {5: 2.5, 15: 5.0, 30: 8.0}
TOLERANCE_DB = 2.5


def test_simulate_anechoic_defaults_reproduce_the_paper_with_their_error():
    from radarlab.cli import cli

    res = CliRunner().invoke(cli, ["simulate", "anechoic"])
    assert res.exit_code == 0, res.output
    print(res.stdout)
    assert "+-SE" in res.stdout  # the standard error is printed
    rows = {}
    for line in res.stdout.splitlines():
        m = re.match(r"^\s*(\d+)\s+(-?[\d.]+)\s+([\d.]+)\s+([\d.]+)\s+(-?[\d.]+)\s*$", line)
        if m:
            rows[int(m[1])] = (float(m[2]), float(m[3]), float(m[5]))
    assert sorted(rows) == [0, 5, 15, 30]
    for n, paper in PAPER_DB.items():
        rise, se, _closed = rows[n]
        assert 0 < se and 3 * se < TOLERANCE_DB, (n, se)
        assert abs(rise - paper) <= TOLERANCE_DB, (n, rise, paper)
    # rising with the number of interferers (each difference is several standard errors)
    for a, b in ((5, 15), (15, 30)):
        assert rows[b][0] > rows[a][0], (rows[a], rows[b])
