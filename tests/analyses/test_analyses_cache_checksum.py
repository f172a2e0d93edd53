"""Issue 16, class 4: the cache cannot lie. A damaged entry (cut short, one float changed in
place, its checksum lost) is a miss: deleted, named in a warning, recomputed."""

from __future__ import annotations

import numpy as np
import pytest
import xarray as xr

from analyses.cache import Cache, CacheWarning


def _ds(value: float = 2.31) -> xr.Dataset:
    return xr.Dataset({"snr_db": ("step", np.array([value, 5.0, 7.5]))}, coords={"step": [0, 1, 2]})


@pytest.fixture()
def cache(tmp_path) -> Cache:
    return Cache(tmp_path / "cache")


def test_a_float_changed_in_place_is_recomputed(cache):
    key = cache.key("t", params={"a": 1})
    path = cache.put_dataset(key, _ds())
    raw = bytearray(path.read_bytes())
    at = raw.find(np.float64(2.31).tobytes())
    assert at > 0
    raw[at : at + 8] = np.float64(42.0).tobytes()
    path.write_bytes(bytes(raw))
    calls = []

    def compute() -> xr.Dataset:
        calls.append(1)
        return _ds()

    with pytest.warns(CacheWarning, match=rf"{path.name}: cache entry does not match its checksum"):
        ds = cache.dataset(key, compute)
    assert calls == [1]
    assert float(ds["snr_db"][0]) == 2.31
    # the recomputed entry is sealed again: the next read is a hit without warning
    assert float(cache.get_dataset(key)["snr_db"][0]) == 2.31


def test_a_truncated_entry_is_a_miss_and_deleted(cache):
    key = cache.key("t", params={"a": 2})
    path = cache.put_dataset(key, _ds())
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    with pytest.warns(CacheWarning, match="changed or cut short"):
        assert cache.get_dataset(key) is None
    assert not path.exists() and not path.with_name(path.name + ".sha256").exists()


def test_a_json_entry_without_checksum_or_changed_is_a_miss(cache):
    key = cache.key("j", params={"b": 1})
    path = cache.put_json(key, {"floor_db": 2.31})
    assert cache.get_json(key) == {"floor_db": 2.31}
    path.write_text('{"floor_db": 42.0}')
    with pytest.warns(CacheWarning, match="does not match its checksum"):
        assert cache.get_json(key) is None
    path = cache.put_json(key, {"floor_db": 2.31})
    path.with_name(path.name + ".sha256").unlink()
    with pytest.warns(CacheWarning, match="has no readable checksum"):
        assert cache.get_json(key) is None
    assert not path.exists()


def test_a_sound_entry_hits_without_warning(cache, recwarn):
    key = cache.key("t", params={"a": 3})
    cache.put_dataset(key, _ds())
    assert cache.get_dataset(key) is not None
    assert not [w for w in recwarn if issubclass(w.category, CacheWarning)]
