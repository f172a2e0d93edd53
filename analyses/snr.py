"""Reference-target SNR against the number of active interferers.

Input: the SNR of every reference target in every frame, dB, as a DataArray with dims
(``frame``, ``target``) and the ``active_interferers`` coordinate; NaN where the target was
not seen in that frame. ADC sessions get it from the chain
(:func:`radarlab.chain.pipeline.process` writes ``reference_snr_db``); detection sessions from
the logged SNR of the detection associated with each target (:func:`target_snr_from_log`).

Averaging across the frames of a step: by default the mean of the dB values (``how="db"``,
what a radar's logged SNR is averaged as); ``how="power"`` averages linear SNR. Frames where a
target was not seen are skipped in the average and counted in ``seen_fraction``. The loss is
the reference step's SNR minus the step's SNR (positive = worse).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from analyses.noise_floor import average_db
from analyses.pd import binomial_se
from analyses.steps import baseline_step, per_step

__all__ = ["snr_steps", "target_snr_from_log"]


def snr_steps(
    snr_db: xr.DataArray,
    *,
    how: str = "db",
    baseline: str | int = "clean",
    target_dim: str = "target",
) -> xr.Dataset:
    """Per-step reference-target SNR and its loss, dB.

    Returns a Dataset with dims (``step``, ``target``): ``snr_db`` (averaged as ``how``
    says over the frames where the target was seen; dB re the frame's noise floor), ``snr_std_db``,
    ``snr_se_db`` (its standard error, SD / sqrt(frames seen)), ``seen_fraction`` and ``n_seen``
    (frames with a finite SNR) and ``snr_loss_db`` (reference step minus this step). Coordinates of the
    target dim (names, ranges) are kept.
    """
    if set(snr_db.dims) != {"frame", target_dim}:
        raise ValueError(f"snr_db must have dims ('frame', '{target_dim}'), got {snr_db.dims}")
    snr_db = snr_db.transpose("frame", target_dim)
    ref = baseline_step(snr_db, baseline)

    def stats(x: xr.DataArray) -> xr.Dataset:
        return xr.Dataset(
            {
                "snr_db": average_db(x, "frame", how),
                "snr_std_db": x.std("frame", skipna=True),
                "seen_fraction": np.isfinite(x).mean("frame"),
                "n_seen": np.isfinite(x).sum("frame"),
            }
        )

    out = per_step(snr_db, stats)  # one pass over the steps for all four
    out["snr_db"].attrs.update(
        {
            "units": "dB",
            "reference": "the frame's noise floor",
            "long_name": f"reference-target SNR ({how}-averaged)",
        }
    )
    out["snr_std_db"].attrs.update({"units": "dB"})
    out["seen_fraction"].attrs.update(
        {"units": "1", "long_name": "fraction of frames with an SNR for the target"}
    )
    out["n_seen"].attrs.update({"units": "1", "long_name": "frames with an SNR for the target"})
    out["seen_fraction_se"] = binomial_se(out["seen_fraction"], out["n_frames"]).assign_attrs(
        units="1", long_name="binomial standard error of the seen fraction"
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        out["snr_se_db"] = (out["snr_std_db"] / np.sqrt(out["n_seen"].where(out["n_seen"] > 1))).assign_attrs(
            units="dB", long_name="standard error of the step's mean SNR (SD / sqrt(frames seen))"
        )
    ref_snr = out["snr_db"].where(out["n_active"] == ref, drop=True).squeeze("step", drop=True)
    out["snr_loss_db"] = (ref_snr - out["snr_db"]).assign_attrs(
        units="dB",
        reference=f"the SNR of the step with {ref} active",
        long_name=f"SNR loss against the step with {ref} active",
    )
    out.attrs = {"averaging": how, "baseline_n_active": int(ref)}
    return out


def target_snr_from_log(detected: xr.DataArray, snr_db: xr.DataArray) -> xr.DataArray:
    """The logged SNR of each reference target per frame: ``snr_db`` where ``detected``,
    NaN elsewhere (both (frame, target), e.g. from :func:`analyses.association.associate_targets`)."""
    return snr_db.where(detected.astype(bool)).assign_attrs(units="dB")
