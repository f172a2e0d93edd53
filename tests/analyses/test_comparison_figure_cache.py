"""A warm ``compare`` reuses the rendered figures: they are cached (checksummed, like every
entry of :class:`analyses.cache.Cache`) under a key made from the keys of the curves they draw."""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from analyses.cache import Cache, CacheWarning
from analyses.comparison import cached_figures, run_comparison
from analyses.report import ReportFigure

ROOT = Path(__file__).resolve().parents[2]
SESSION = ROOT / "fixtures" / "anechoic-radar-b"


def _maker(calls: list[int]):
    def make(notes: list[str]) -> list[ReportFigure]:
        calls.append(1)
        notes.append("signal maps left out")
        return [ReportFigure("fig-a", "caption a", "cG5n"), ReportFigure("fig-b", "caption b", "AAAA")]

    return make


def test_figures_are_rendered_once_per_key_with_their_notes(tmp_path):
    cache, calls = Cache(tmp_path), []
    first_warns: list[str] = ["before"]
    first = cached_figures(cache, "k1", _maker(calls), first_warns)
    again_warns: list[str] = ["before"]
    again = cached_figures(cache, "k1", _maker(calls), again_warns)
    assert calls == [1] and (cache.misses, cache.hits) == (1, 1)
    assert again == first and again_warns == first_warns == ["before", "signal maps left out"]
    cached_figures(cache, "k2", _maker(calls), [])  # another key (changed curves): rendered again
    assert calls == [1, 1]


def test_a_damaged_figure_entry_is_rendered_again(tmp_path):
    cache, calls = Cache(tmp_path), []
    first = cached_figures(cache, "k1", _maker(calls), [])
    (entry,) = tmp_path.glob("*/k1.json")
    entry.write_text(entry.read_text().replace("cG5n", "cG5o"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        back = cached_figures(cache, "k1", _maker(calls), [])
    assert calls == [1, 1] and back == first
    assert any(issubclass(w.category, CacheWarning) and "k1.json" in str(w.message) for w in caught)


def test_a_disabled_cache_renders_every_time(tmp_path):
    cache, calls = Cache(tmp_path, enabled=False), []
    cached_figures(cache, "k1", _maker(calls), [])
    cached_figures(cache, "k1", _maker(calls), [])
    assert calls == [1, 1] and not any(tmp_path.iterdir())


def test_a_warm_compare_renders_no_figure_and_writes_the_same_report(tmp_path, monkeypatch):
    cache = Cache(tmp_path / "cache")
    cold = run_comparison(SESSION, out_dir=tmp_path / "cold", simulate=False, cache=cache)
    assert cache.misses == 2 and cache.hits == 0  # the measured curves and the figures

    def no_rendering(*args, **kwargs):
        raise AssertionError("a warm run rendered figures")

    monkeypatch.setattr("analyses.compare_figures.compare_figures", no_rendering)
    warm_cache = Cache(tmp_path / "cache")
    warm = run_comparison(SESSION, out_dir=tmp_path / "warm", simulate=False, cache=warm_cache)
    assert (warm_cache.hits, warm_cache.misses) == (2, 0)
    assert warm.files["html"].read_bytes() == cold.files["html"].read_bytes()
    assert warm.metrics["warnings"] == cold.metrics["warnings"]
    with pytest.raises(AssertionError, match="rendered figures"):  # the patch is what a cold run calls
        run_comparison(SESSION, out_dir=tmp_path / "third", simulate=False, cache=Cache(tmp_path / "other"))
