"""radarlab: automotive-radar interference experiments.

Files -> ``ingest`` -> xarray datasets (:mod:`radarlab.datasets`) -> :mod:`radarlab.chain`
-> :mod:`analyses` -> reports and the rerun viewer; :mod:`radarlab.sim` produces the same
datasets as ``ingest``.
"""

from radarlab.errors import InputError, RadarlabError, SchemaError
from radarlab.waveform import RADAR_A, Waveform

__version__ = "0.1.0"
__all__ = ["RADAR_A", "InputError", "RadarlabError", "SchemaError", "Waveform", "__version__"]
