"""``radarlab compare`` on every bundled session: the report folder, the HTML (figures present,
numbers equal to metrics.json), the cache, --check, --json, and bad input."""

from __future__ import annotations

import base64
import json
import shutil
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from radarlab.cli import cli, main

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
SESSIONS = sorted(p.name for p in FIXTURES.iterdir() if (p / "session.toml").is_file())
ADC_FIGURES = {"fig-noise-floor", "fig-snr", "fig-range", "fig-detectors", "fig-signal-maps", "fig-setup"}
LOG_FIGURES = {"fig-snr", "fig-range", "fig-setup"}


class _Page(HTMLParser):
    """Figures (id -> PNG bytes) and every element carrying a data-key (key -> text)."""

    def __init__(self) -> None:
        super().__init__()
        self.figures: dict[str, bytes] = {}
        self.keyed: dict[str, str] = {}
        self._figure: str | None = None
        self._key: str | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "figure":
            self._figure = a.get("id")
        if tag == "img" and self._figure and a.get("src", "").startswith("data:image/png;base64,"):
            self.figures[self._figure] = base64.b64decode(a["src"].split(",", 1)[1])
        if "data-key" in a:
            self._key = a["data-key"]
            self.keyed[self._key] = ""

    def handle_data(self, data):
        if self._key is not None:
            self.keyed[self._key] += data

    def handle_endtag(self, tag):
        if tag in ("td", "span"):
            self._key = None
        if tag == "figure":
            self._figure = None


def _lookup(metrics: dict, key: str):
    value = metrics
    for part in key.split("."):
        value = value[int(part)] if isinstance(value, list) else value[part]
    return value


def _formatted(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "pass" if value else "fail"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return value
    return f"{value:.2f}"


def _compare(args: list[str], cache: Path):
    return CliRunner().invoke(cli, ["compare", *args, "--cache-dir", str(cache)], catch_exceptions=False)


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """Run compare once on every bundled session (the slow part, shared by the tests)."""
    base = tmp_path_factory.mktemp("compare")
    cache = base / "cache"
    out = {}
    for name in SESSIONS:
        res = _compare([str(FIXTURES / name), "-o", str(base / name)], cache)
        assert res.exit_code == 0, res.output
        out[name] = (base / name, res)
    return base, cache, out


def test_every_bundled_session_is_there():
    assert {"field-radar-a", "anechoic-radar-a", "field-radar-b"} <= set(SESSIONS)
    size = sum(f.stat().st_size for f in FIXTURES.rglob("*") if f.is_file())
    assert size < 30e6  # under 30 MB in all (issue 14: enough frames per step for a verdict)


@pytest.mark.parametrize("name", SESSIONS)
def test_report_html_has_figures_and_the_numbers_of_metrics_json(reports, name):
    _, _, out = reports
    folder, res = out[name]
    for f in ("report.html", "metrics.json", "curves_measured.nc", "curves_simulated.nc"):
        assert (folder / f).is_file(), f
    metrics = json.loads((folder / "metrics.json").read_text())
    page = _Page()
    html = (folder / "report.html").read_text()
    page.feed(html)
    assert "http://" not in html and "https://" not in html  # self-contained, readable offline
    expected = ADC_FIGURES if metrics["session"]["kind"] == "adc" else LOG_FIGURES
    assert expected <= set(page.figures)
    for png in page.figures.values():
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 2000
    # every keyed number in the page is the JSON number, as printed
    assert any(k.startswith("agreement.0.steps.") for k in page.keyed)
    for key, text in page.keyed.items():
        assert text.strip() == _formatted(_lookup(metrics, key)), key
    # the agreement numbers follow from the per-step table
    for a in metrics["agreement"]:
        diffs = [s["measured_db"] - s["simulated_db"] for s in a["steps"]]
        assert [s["difference_db"] for s in a["steps"]] == pytest.approx(diffs)
        assert a["max_abs_difference_db"] == pytest.approx(max(abs(d) for d in diffs))
        # the verdicts follow from the differences, the tolerance and the combined errors
        for st in a["steps"]:
            se_m = max(st["measured_se_db"], st["recording_sd_db"])
            combined = (se_m**2 + st["simulated_se_db"] ** 2) ** 0.5
            assert st["combined_se_db"] == pytest.approx(combined)
            d, tol = abs(st["difference_db"]), a["tolerance_db"]
            want = "pass" if d <= tol else "fail" if d > tol + 2 * combined else "inconclusive"
            assert st["verdict"] == want
            assert st["measured_lo_db"] <= st["measured_db"] + 1e-9 <= st["measured_hi_db"] + 2e-9
        verdicts = {st["verdict"] for st in a["steps"]}
        want = "fail" if "fail" in verdicts else "pass" if verdicts == {"pass"} else "inconclusive"
        assert a["verdict"] == want and a["passed"] == (want == "pass")
    assert metrics["verdict"] == metrics["agreement"][0]["verdict"]
    # the twin ran many more frames per step than the recording has
    assert metrics["twin_frames_per_step"] >= 8 * max(metrics["measured"]["n_frames"])
    assert metrics["simulated"]["n_frames"] == [metrics["twin_frames_per_step"]] * len(
        metrics["simulated"]["n_frames"]
    )
    assert metrics["primary_curve"] == metrics["agreement"][0]["name"]
    # the summary table is printed at the end
    assert f"agreement on {metrics['primary_curve']}" in res.stdout


def test_second_run_reuses_the_cache_and_gives_the_same_numbers(reports, tmp_path):
    base, cache, out = reports
    name = "field-radar-a"
    res = CliRunner().invoke(
        cli,
        ["compare", str(FIXTURES / name), "-o", str(tmp_path / "again"), "--cache-dir", str(cache), "--json"],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    head = json.loads(res.stdout.strip().splitlines()[-1])
    assert head["cache"] == {"hits": 4, "misses": 0}  # measured, twin, mitigation evaluation, figures
    first = json.loads((out[name][0] / "metrics.json").read_text())
    again = json.loads((tmp_path / "again" / "metrics.json").read_text())
    assert again == first
    assert head["passed"] == first["passed"]
    assert head["max_abs_difference_db"] == pytest.approx(first["max_abs_difference_db"])


def test_check_fails_on_fail_only(reports, tmp_path):
    _, cache, out = reports
    for name in SESSIONS:
        metrics = json.loads((out[name][0] / "metrics.json").read_text())
        res = _compare([str(FIXTURES / name), "-o", str(tmp_path / name), "--check"], cache)
        # inconclusive (too few frames to tell) passes the check; fail does not
        assert res.exit_code == (1 if metrics["verdict"] == "fail" else 0), (name, metrics["verdict"])
        if res.exit_code:
            assert "two combined standard errors" in res.stderr
    name = "field-radar-a"
    metrics = json.loads((out[name][0] / "metrics.json").read_text())
    loose = metrics["max_abs_difference_db"] + 0.01
    ok = _compare(
        [str(FIXTURES / name), "-o", str(tmp_path / "ok"), "--check", "--tolerance", f"{loose:.4f}"], cache
    )
    assert ok.exit_code == 0
    assert json.loads((tmp_path / "ok" / "metrics.json").read_text())["verdict"] == "pass"


def test_mitigation_section_and_bad_mitigation_name(reports, tmp_path, capsys):
    _, _, out = reports
    metrics = json.loads((out["field-radar-a"][0] / "metrics.json").read_text())
    ev = metrics["mitigation_eval"]
    assert set(ev["methods"]) == {"none", "zero", "taper", "ar"}
    assert ev["methods"]["none"]["noise_rise_db"] == pytest.approx(
        metrics["measured"]["noise_rise_db"], abs=1e-6
    )
    html = (out["field-radar-a"][0] / "report.html").read_text()
    assert 'id="fig-mitigation"' in html and 'id="mitigation"' in html
    # a bad name is refused before any work (no report folder appears)
    rc = main(["compare", str(FIXTURES / "field-radar-a"), "-o", str(tmp_path / "r"), "--mitigate", "bogus"])
    assert rc == 1 and "unknown mitigation 'bogus'" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_twin_seed_is_independent_of_the_manifest(reports):
    _, _, out = reports
    for name in SESSIONS:
        text = (FIXTURES / name / "session.toml").read_text()
        assert "seed" not in text.split("[simulation]", 1)[1].split("[", 1)[0]
        metrics = json.loads((out[name][0] / "metrics.json").read_text())
        assert metrics["seed"] == 20261214


def _copy(name: str, tmp_path: Path) -> Path:
    dst = tmp_path / name
    shutil.copytree(FIXTURES / name, dst)
    return dst


def test_manifest_that_disagrees_with_its_files_is_a_clear_error(tmp_path, capsys):
    s = _copy("anechoic-radar-a", tmp_path)
    toml = s / "session.toml"
    toml.write_text(
        toml.read_text().replace(
            "[receiver]",
            "[waveform]\ncarrier_hz = 76.889e9\n"
            "slope_hz_per_s = 26e12\nsample_rate_hz = 25e6\nn_samples = 400\n"
            "chirp_duration_s = 18.88e-6\npri_s = 27.4e-6\nn_chirps = 16\nframe_rate_hz = 15.0\n"
            "n_rx = 2\n\n[receiver]",
        )
    )
    rc = main(["compare", str(s), "-o", str(tmp_path / "r"), "--no-sim", "--no-cache"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "disagrees with its waveform file" in err and "n_samples = 400" in err and "session.toml" in err
    assert not (tmp_path / "r" / "report.html").exists()


def test_missing_data_file_is_a_clear_error(tmp_path, capsys):
    s = _copy("field-radar-b", tmp_path)
    (s / "detections.csv").unlink()
    rc = main(["compare", str(s), "-o", str(tmp_path / "r"), "--no-sim", "--no-cache"])
    assert rc == 1
    assert "detections.csv" in capsys.readouterr().err


def test_no_clean_step_and_missing_target_are_warnings_in_the_report(tmp_path):
    s = _copy("anechoic-radar-a", tmp_path)
    toml = s / "session.toml"
    text = toml.read_text()
    # every frame has interferers on, and a reference target stands where nothing is
    text = text.replace("start_frame = 0\nactive = []", "start_frame = 0\nactive = [1, 2]")
    text = text.replace(
        "[[interferers]]",
        '[[targets]]\nname = "ghost"\nrcs_dbsm = 10.0\nrange_m = 12.0\nazimuth_deg = 0.0\n\n[[interferers]]',
        1,
    )
    toml.write_text(text)
    res = CliRunner().invoke(
        cli,
        ["compare", str(s), "-o", str(tmp_path / "r"), "--no-sim", "--no-cache", "--json"],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    warns = " ".join(metrics["warnings"])
    assert "no interference-free step" in warns
    assert "reference target ghost at 12 m" in warns
    html = (tmp_path / "r" / "report.html").read_text()
    assert html.count('class="warn"') == len(metrics["warnings"])
    assert metrics["passed"] is None and metrics["measured"]["attrs"]["baseline_n_active"] == 2


def test_reproduce_writes_the_claims_table(reports, tmp_path):
    base, cache, out = reports
    md = tmp_path / "reproduction.md"
    res = CliRunner().invoke(
        cli,
        ["reproduce", "--json", "-o", str(md), "--cache-dir", str(cache), "--mc-frames", "60"],
        catch_exceptions=False,
    )
    assert res.exit_code == 0, res.output
    rows = json.loads(res.stdout.strip().splitlines()[-1])["claims"]
    assert len(rows) >= 10
    for r in rows:
        if r["paper"] is not None and r["radarlab"] is not None:
            assert r["difference"] == pytest.approx(r["radarlab"] - r["paper"])
    field = json.loads((out["field-radar-a"][0] / "metrics.json").read_text())
    agree = next(r for r in rows if "largest measured-vs-simulated" in r["claim"])
    assert agree["paper"] == 1.5 and agree["radarlab"] == pytest.approx(field["max_abs_difference_db"])
    rise = next(
        r
        for r in rows
        if r["claim"].startswith("Radar A field: noise-floor rise")
        and r["source"].startswith("field-radar-a, measured")
    )
    assert rise["radarlab"] == pytest.approx(field["measured"]["noise_rise_db"][-1])
    assert rise["error"] == pytest.approx(field["measured"]["noise_rise_se_db"][-1])
    sim = [r for r in rows if r["source"].startswith("simulator preset")]
    assert len(sim) == 8 and all(r["paper"] in (2.5, 5.0, 8.0, 6.5) for r in sim)
    drop = [r for r in rows if r["claim"].startswith("Radar B anechoic: reference-target SNR drop")]
    assert [r["paper"] for r in drop] == [1.0, 1.0, 2.5, 2.5, 4.0, 4.0]
    text = md.read_text()
    assert text.startswith("## Reproduction of the paper's claims")
    assert text.count("\n| ") == len(rows) + 1  # header + one line per claim


def test_rerun_writes_an_rrd(reports, tmp_path):
    from rerun.chunk import RrdReader

    _, cache, _ = reports
    res = _compare(
        [str(FIXTURES / "anechoic-radar-a"), "-o", str(tmp_path / "r"), "--no-sim", "--rerun"], cache
    )
    assert res.exit_code == 0, res.output
    rrd = tmp_path / "r" / "anechoic-radar-a.rrd"
    assert rrd.is_file()
    assert RrdReader(str(rrd)).recordings()


def test_similar_waveforms_are_marked_where_radars_21_to_30_come_on(reports):
    _, _, out = reports
    metrics = json.loads((out["field-radar-b"][0] / "metrics.json").read_text())
    m = metrics["measured"]
    assert m["attrs"]["first_similar_n_active"] == 21
    assert m["attrs"]["similar_interferers"] == ",".join(str(i) for i in range(21, 31))
    assert m["n_similar_active"] == [max(0, n - 20) for n in m["n_active"]]
    assert all(v is None for v in m["extra_loss_db"][:21])
    assert all(v is not None for v in m["extra_loss_db"][21:])


def test_the_generator_makes_the_committed_fixtures(tmp_path):
    import sys

    import numpy as np
    import pandas as pd

    sys.path.insert(0, str(FIXTURES))
    try:
        import make_fixtures
    finally:
        sys.path.remove(str(FIXTURES))
    for name in ("anechoic-radar-b", "anechoic-radar-a"):
        made = make_fixtures.make_fixture(name, tmp_path)
        ref = FIXTURES / name
        assert sorted(p.name for p in made.iterdir()) == sorted(p.name for p in ref.iterdir())
        assert (made / "session.toml").read_text() == (ref / "session.toml").read_text()
        for f in made.iterdir():
            if f.suffix == ".bin":
                a = np.frombuffer(f.read_bytes(), dtype="<i2").astype(int)
                b = np.frombuffer((ref / f.name).read_bytes(), dtype="<i2").astype(int)
                assert a.shape == b.shape and np.abs(a - b).max() <= 1
            elif f.suffix == ".csv":
                a, b = pd.read_csv(f), pd.read_csv(ref / f.name)
                assert a.shape == b.shape
                np.testing.assert_allclose(a.to_numpy(float), b.to_numpy(float), atol=0.02)
            else:
                assert f.read_text() == (ref / f.name).read_text()


def test_metrics_json_follows_its_schema(reports, tmp_path):
    """Every written metrics.json validates against analyses/metrics.schema.json, and the schema
    rejects what breaks the contract (a missing key, a wrong verdict)."""
    jsonschema = pytest.importorskip("jsonschema")
    from analyses.metrics import Metrics, load_schema

    schema = load_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    assert set(schema["required"]) == set(Metrics.__annotations__)
    _, _, out = reports
    for name in out:
        metrics = json.loads((out[name][0] / "metrics.json").read_text())
        jsonschema.validate(metrics, schema)
    broken = dict(metrics)
    broken.pop("verdict")
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**metrics, "verdict": "maybe"}, schema)


# --- the report as a reader sees it --------------------------------------------------------

_CHROMIUM = next(
    (p for p in ("chromium", "chromium-browser", "google-chrome", "/usr/bin/chromium") if shutil.which(p)),
    None,
)


class _Tables(HTMLParser):
    """Text of the tables with the given ids, and every <img> src of the page."""

    def __init__(self, ids: tuple[str, ...]) -> None:
        super().__init__()
        self.ids = ids
        self.text: dict[str, str] = {i: "" for i in ids}
        self.images: list[str] = []
        self._in: str | None = None
        self._depth = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag == "table":
            if self._in is not None:
                self._depth += 1
            elif a.get("id") in self.ids:
                self._in, self._depth = a["id"], 0

    def handle_endtag(self, tag):
        if tag == "table" and self._in is not None:
            if self._depth == 0:
                self._in = None
            else:
                self._depth -= 1

    def handle_data(self, data):
        if self._in is not None:
            self.text[self._in] += data + " "


def _headline_problems(html: str, metrics: dict) -> list[str]:
    """What a reader must not meet in the headline: a metric key, a -1 for 'never', a missing row."""
    import re

    page = _Tables(("headline", "degradation"))
    page.feed(html)
    text = page.text["headline"] + " " + page.text["degradation"]
    problems = []
    if not page.text["headline"].strip():
        problems.append("no headline table")
    keys = set()
    for src in metrics["headline"].values():
        keys |= {k.split("[", 1)[0] for k in src}
    keys |= {k for k in metrics["measured"] if k not in ("attrs", "targets")}
    for key in sorted(keys):
        if "_" in key and re.search(rf"\b{re.escape(key)}\b", text):
            problems.append(f"metric key {key!r} in the headline")
    if re.search(r"\w\[\w+\]", text):
        problems.append("a key[target] in the headline")
    if re.search(r"(?<![\w.])[-−]1(?![\d.])", text):
        problems.append("-1 in the headline")
    if "degraded_from_n_active" in metrics["measured"] and "never" not in text:
        if None in metrics["measured"]["degraded_from_n_active"].values():
            problems.append("a never-degraded target not shown as 'never'")
    return problems


@pytest.mark.parametrize("name", SESSIONS)
def test_report_headline_is_named_rows_with_units(reports, name):
    _, _, out = reports
    folder, _ = out[name]
    metrics = json.loads((folder / "metrics.json").read_text())
    html = (folder / "report.html").read_text()
    assert _headline_problems(html, metrics) == []
    for f in metrics["findings"]:
        assert f["unit"] and f["sentence"].endswith(".")
        assert "-1" not in f["measured_text"] + f["simulated_text"]
    # every statistic of a finding has its error or says it is a count
    for f in metrics["findings"]:
        if f["kind"] in ("noise", "snr", "range") and f["measured"] is not None:
            assert f["measured_se"] is not None and f["measured_n"], f["quantity"]


def test_the_headline_check_catches_a_raw_key_and_a_sentinel():
    metrics = {"headline": {"measured": {"lost_from_n_active[cr20]": -1}}, "measured": {"n_active": [0]}}
    bad = '<table id="headline"><tr><td>lost_from_n_active[cr20]</td><td>-1</td></tr></table>'
    problems = _headline_problems(bad, metrics)
    assert any("metric key" in p for p in problems) and "-1 in the headline" in problems
    good = (
        '<table id="headline"><tr><th>cr20 lost</th><td>never (up to 30)</td><td>-12.5 dB</td></tr></table>'
    )
    assert _headline_problems(good, metrics) == []


@pytest.mark.skipif(_CHROMIUM is None, reason="headless Chromium is not installed (apt-get install chromium)")
@pytest.mark.parametrize("name", SESSIONS)
def test_report_renders_in_headless_chromium(reports, name, tmp_path):
    """Screenshot of report.html: the page renders (a PNG that is not blank), every figure is a
    PNG data URI that decodes, and the headline has no metric key and no -1."""
    import io
    import subprocess

    from PIL import Image

    _, _, out = reports
    folder, _ = out[name]
    html = (folder / "report.html").read_text()
    shot = tmp_path / "report.png"
    cmd = [
        _CHROMIUM,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={shot}",
        "--window-size=1200,3000",
        (folder / "report.html").resolve().as_uri(),
    ]
    subprocess.run(cmd, check=True, capture_output=True, timeout=180)
    img = Image.open(shot).convert("L")
    assert img.size == (1200, 3000)
    pixels = np.asarray(img)
    assert (pixels < 200).mean() > 0.02, "the screenshot is blank"  # text, tables and figures drawn
    assert pixels.std() > 20
    page = _Tables(())
    page.feed(html)
    assert page.images, "no figure in the page"
    for src in page.images:
        assert src.startswith("data:image/png;base64,"), src[:40]
        figure = Image.open(io.BytesIO(base64.b64decode(src.split(",", 1)[1])))
        figure.verify()
        assert figure.format == "PNG"
    metrics = json.loads((folder / "metrics.json").read_text())
    assert _headline_problems(html, metrics) == []
