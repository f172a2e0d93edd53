"""The 3GPP highway PD study (see ``docs/highway.md`` for the model and its calibrations).

Modules: ``drop`` (the 3GPP drop, motion, line of sight), ``geometry`` (paths, walls,
blockage), ``topology`` (installation topologies, mounts, antennas, radar draws), ``mosarim``
(the four MOSARIM mitigation techniques), ``study`` (configurations, settings, drop and host
draws), ``detection`` (the target's clean margin, the CA-CFAR at the test cells), ``dwell``
(one task's dwells), ``sweep`` (the dask Monte Carlo and the PD dataset), ``stats``
(drop-level statistics), ``attribution`` (what masked a missed dwell). Nothing is imported
here, so importing one module does not load the others.
"""
