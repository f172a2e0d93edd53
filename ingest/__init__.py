"""Readers of radar recordings into radarlab's xarray data model.

``open_recording(path)`` opens any supported file or a session folder; each format has its
own module (``dca1000``, ``pcap``, ``mmwcas``, ``csvlog`` ...) registered in
:mod:`ingest.formats`, and an ``xr.open_dataset(path, engine="radarlab_<format>")`` backend.
"""

from ingest.manifest import load_session
from ingest.recording import open_recording, open_session
from radarlab.session import Session

__all__ = ["Session", "load_session", "open_recording", "open_session"]
