"""Implementations of the ``radarlab`` sub-commands, one module each (see :mod:`radarlab.cli`)."""
