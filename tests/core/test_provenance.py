"""The code fingerprint that keys caches changes with the code and nothing else."""

from __future__ import annotations

import importlib.util

from radarlab import provenance


def _fake_packages(tmp_path, monkeypatch, body: str) -> str:
    for name in provenance._PACKAGES:
        pkg = tmp_path / name
        pkg.mkdir(exist_ok=True)
        (pkg / "__init__.py").write_text(f"# {name}\n")
        (pkg / "mod.py").write_text(body if name == "radarlab" else "")
    real = importlib.util.find_spec

    def find_spec(name, *args):
        if name in provenance._PACKAGES:
            return importlib.util.spec_from_file_location(name, tmp_path / name / "__init__.py")
        return real(name, *args)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    provenance.code_fingerprint.cache_clear()
    try:
        return provenance.code_fingerprint()
    finally:
        provenance.code_fingerprint.cache_clear()


def test_fingerprint_follows_the_source(tmp_path, monkeypatch):
    a = _fake_packages(tmp_path, monkeypatch, "x = 1\n")
    again = _fake_packages(tmp_path, monkeypatch, "x = 1\n")
    b = _fake_packages(tmp_path, monkeypatch, "x = 2\n")
    assert a == again and a != b and len(a) == 16


def test_real_fingerprint_and_version():
    p = provenance.provenance()
    assert p["radarlab_version"] == __import__("radarlab").__version__
    assert len(p["code_fingerprint"]) == 16 and int(p["code_fingerprint"], 16) >= 0
