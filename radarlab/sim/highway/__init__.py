"""The 3GPP highway PD study (see ``docs/highway.md`` for the model and its calibrations).

Modules: ``drop`` (the 3GPP drop, motion, line of sight), ``geometry`` (paths, walls,
blockage), ``topology`` (installation topologies, mounts, antennas, radar draws), ``mosarim``
(the four MOSARIM mitigation techniques), ``study`` (configurations, host, target, one task),
``sweep`` (the dask Monte Carlo and the PD dataset), ``attribution`` (what masked a missed
dwell). Nothing is imported here, so importing one module does not load the others.
"""
