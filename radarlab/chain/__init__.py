"""The processing chain: ADC cube -> range / Doppler / angle spectra -> maps, noise floor,
detections.

Modules (one job each): :mod:`~radarlab.chain.windows` (float32 windows),
:mod:`~radarlab.chain.fft` (range and Doppler FFTs, physical axes and sign conventions),
:mod:`~radarlab.chain.integrate` (non-coherent channel integration, dB),
:mod:`~radarlab.chain.angle` (angle FFT over a uniform linear virtual array),
:mod:`~radarlab.chain.cfar` (CA- and OS-CFAR, 1-D and 2-D, threshold from a design P_fa),
:mod:`~radarlab.chain.threshold` (fixed threshold, calibrated once),
:mod:`~radarlab.chain.peaks` (peak grouping), :mod:`~radarlab.chain.noise` (noise floor and
reference SNR), :mod:`~radarlab.chain.detections` (detection datasets),
:mod:`~radarlab.chain.pipeline` (``process``: all of it, frame block by frame block) and
:mod:`~radarlab.chain.mitigation` / :mod:`~radarlab.chain.bursts` (interference mitigation on
the raw samples).
"""
