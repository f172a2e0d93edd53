# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Interference through the processing chain
#
# Raw ADC samples let us watch interference travel through the chain of an FMCW radar:
#
# 1. **time–chirp** (|ADC| of one channel): a chirp hit by an interferer carries a short,
#    strong burst — a vertical stripe over part of the chirp's duration;
# 2. **range FFT** (range–chirp map): the burst is a chirp in the IF, so it spreads over many
#    range bins — the stripe now covers the whole range axis;
# 3. **Doppler FFT** and non-coherent integration over channels (range–Doppler map): a few hit
#    chirps out of many are an impulse in slow time, so their energy smears over every Doppler
#    bin — horizontal bands, a raised noise floor;
# 4. **CFAR**: the raised floor costs SNR on the reference target and, with a fixed
#    threshold, produces false detections.
#
# Run it with `pip install -e ".[notebook]"` and
# `jupytext --to notebook --execute notebooks/processing_chain.py` (writes the executed
# `notebooks/processing_chain.ipynb`, which git ignores).
#
# The notebook loads a bundled session (``fixtures/<name>/session.toml``, found beside the
# notebook or in the checkout radarlab is imported from) or, where none is bundled, says so and
# simulates a small anechoic-chamber layout (`radarlab.sim.presets`), and runs every
# step with the project's own chain (`radarlab.chain`), so the figures are what
# `radarlab process` computes.

# %% tags=["parameters"]
session = "auto"  # a session folder or session.toml; "auto": the first bundled ADC fixture, else simulate
n_frames = 6  # frames to simulate (simulation only)
n_chirps = 512  # chirps per frame (simulation only; Radar A has 512)
seed = 3  # simulation seed (3: all three interfered frames are hit)
channel = 0  # channel shown in the single-channel maps
max_frames = 8  # frames with maps in the rerun view
figure_dpi = 100  # resolution of the inline figures

# %%
# %matplotlib inline
# ruff: noqa: E402, B018  (notebook: cells import what they use; a cell ends with the figure it shows)
from pathlib import Path

import matplotlib
import numpy as np

from radarlab.chain.fft import doppler_fft, range_fft
from radarlab.chain.integrate import noncoherent_integration, to_db
from radarlab.chain.pipeline import ChainConfig, process
from radarlab.datasets import is_adc
from radarlab.viz.figures import noise_floor_figure, plot_map, signal_maps_figure, top_view_figure
from radarlab.viz.maps import complete_frames, frame_maps, map_scales, pick_compare_frames

config = ChainConfig()  # Hann windows, CA-CFAR at Pfa 1e-4, mean noise floor
matplotlib.rcParams["figure.dpi"] = figure_dpi


def fixture_roots():
    """Where bundled sessions may be: ``fixtures/`` beside the notebook's folder (the kernel
    runs in it under jupytext/nbclient) or above the working folder, then the checkout that
    radarlab is imported from (so the notebook finds them when run from anywhere)."""
    import radarlab

    here = Path.cwd()
    candidates = [d / "fixtures" for d in (here, *here.parents[:2])]
    candidates.append(Path(radarlab.__file__).resolve().parents[1] / "fixtures")
    return candidates


def bundled_adc_session():
    """The first fixture session whose recording holds raw ADC samples, or None (saying why)."""
    from ingest.formats import FORMATS
    from ingest.manifest import load_session

    roots = [d for d in fixture_roots() if d.is_dir()]
    if not roots:
        looked = ", ".join(str(d) for d in fixture_roots())
        print(f"no bundled sessions found (looked in {looked}): simulating instead")
        return None
    for manifest in sorted(roots[0].glob("*/session.toml")):
        s = load_session(manifest)
        if (
            s.recording is not None
            and FORMATS.get(s.recording.format)
            and FORMATS[s.recording.format].kind in ("adc", "any")
        ):
            return manifest
    print(f"no bundled ADC session in {roots[0]}: simulating instead")
    return None


source = bundled_adc_session() if session == "auto" else session

# %% [markdown]
# ## Load the data
#
# A session opens through `ingest.open_recording`, which applies its activation plan (how many
# interferers were on in each frame). The simulated fallback keeps the chamber's 30 USRR
# interferers and its corner reflector, switched off for the first half of the frames and all
# on for the second half.

# %%
ds = None
if source is not None:
    from ingest.manifest import load_session
    from ingest.recording import open_recording

    setup = load_session(source)
    ds = open_recording(source)
    if not is_adc(ds):
        print(f"{source}: a detection log, no raw ADC samples; simulating instead")
        ds = None
if ds is None:
    from radarlab.sim import scenes
    from radarlab.sim.ifsim import simulate_adc
    from radarlab.sim.presets import preset_session

    setup = preset_session("anechoic")
    ids = frozenset(p.id for p in setup.interferers)
    half = max(1, n_frames // 2)
    setup = scenes.with_activation(setup, ((0, frozenset()), (half, ids)))
    setup = scenes.with_chirps(scenes.with_frames(setup, n_frames), n_chirps)
    rng = np.random.default_rng(seed)
    ds = simulate_adc(scenes.host_of(setup), scenes.build_scene(setup, rng), n_frames=n_frames, rng=rng)
target_ranges_m = [t.range_m for t in setup.targets]
print(f"{ds.attrs['source']} of radar {ds.attrs['radar']}: {dict(ds.sizes)}")
print("active interferers per frame:", ds["active_interferers"].values)

# %% [markdown]
# ## The whole run through the chain
#
# `process` works frame block by frame block (bounded memory) and returns the data model: a
# tree with the group `maps` (range–Doppler maps, the noise floor per frame, the
# reference-target SNR) and the group `detections` (the CFAR detections, the same detection
# dataset a radar's own log gives).
# We use the noise floor to pick the two frames to compare: the first interference-free frame
# and, among the frames with the most interferers on, the one they hit hardest.

# %%
tree = process(ds, config, target_ranges_m=target_ranges_m)
result, detections = tree["maps"].to_dataset(), tree["detections"].to_dataset()
i_clean, i_hit = pick_compare_frames(
    ds["active_interferers"].values, result["noise_floor_db"].values, complete_frames(ds)
)  # frames with lost chirps only as a last resort
i_clean = 0 if i_clean is None else i_clean
i_hit = ds.sizes["frame"] - 1 if i_hit is None else i_hit
clean, hit = (
    frame_maps(ds.isel(frame=[i]), config, channel=channel, target_ranges_m=target_ranges_m)[0]
    for i in (i_clean, i_hit)
)
scales = map_scales(clean)  # fixed colour limits from the clean frame: noise floor + 60 dB
print(
    f"clean frame {clean.frame}: noise floor {clean.noise_floor_db:.1f} dB; "
    f"interfered frame {hit.frame} ({hit.active_interferers} on): {hit.noise_floor_db:.1f} dB; "
    f"rise {hit.noise_floor_db - clean.noise_floor_db:.1f} dB"
)

# %% [markdown]
# ## Step 1 — raw samples: the time–chirp map
#
# |ADC| of one channel, chirps across, fast time up. An interference burst is a short bright
# vertical stripe where the interferer's ramp crossed the host's IF band.

# %%
from matplotlib.figure import Figure

fig = Figure(figsize=(12, 4), layout="constrained")
for ax, maps, title in zip(fig.subplots(1, 2), (clean, hit), ("interference-free", "interfered")):
    plot_map(ax, maps, "time_chirp", scales)
    ax.set_title(f"time–chirp, {title} (frame {maps.frame})")
fig

# %% [markdown]
# ## Step 2 — range FFT: the range–chirp map
#
# `radarlab.chain.fft.range_fft` windows every chirp (Hann, noise-scaled) and transforms fast
# time into range. Here it is run by hand on the interfered frame and checked against the
# chain's own range profile; the burst energy now spans the whole range axis of the hit chirps.

# %%
frame_ds = ds.isel(frame=[i_hit]).load()
profile = range_fft(frame_ds, window=config.range_window)
by_hand_db = 20 * np.log10(np.abs(profile.isel(frame=0, channel=channel).values) + 1e-30)
# float32 arithmetic: equal to a few thousandths of a dB (the largest gaps sit in the deepest nulls)
print(
    f"range FFT by hand vs chain's range profile: max difference "
    f"{np.abs(by_hand_db - hit.range_chirp_db.values).max():.4f} dB"
)
# the median over range of each chirp is its noise level (the few target bins do not move it)
per_chirp_db = hit.range_chirp_db.median("range").values
rise = per_chirp_db - np.median(clean.range_chirp_db.median("range").values)
print(f"chirps with more than 3 dB of added energy: {np.flatnonzero(rise > 3).tolist()}")

fig = Figure(figsize=(12, 4), layout="constrained")
for ax, maps, title in zip(fig.subplots(1, 2), (clean, hit), ("interference-free", "interfered")):
    plot_map(ax, maps, "range_chirp", scales)
    ax.set_title(f"range–chirp, {title} (frame {maps.frame})")
fig

# %% [markdown]
# ## Step 3 — Doppler FFT and channel integration: the range–Doppler map
#
# `doppler_fft` transforms slow time (chirps) into radial velocity; the channels are then
# integrated non-coherently. The hit chirps are an impulse in slow time, so their energy
# spreads over every Doppler bin: the noise floor rises across the whole map.

# %%
rd_db = to_db(noncoherent_integration(doppler_fft(profile, window=config.doppler_window), dim="channel"))
print(
    f"Doppler FFT by hand vs chain's range–Doppler map: max difference "
    f"{np.abs(rd_db.isel(frame=0).values - hit.range_doppler_db.values).max():.4f} dB"
)

fig = Figure(figsize=(12, 4), layout="constrained")
for ax, maps, title in zip(fig.subplots(1, 2), (clean, hit), ("interference-free", "interfered")):
    plot_map(ax, maps, "range_doppler", scales)
    ax.set_title(f"range–Doppler, {title} (frame {maps.frame}), NF {maps.noise_floor_db:.1f} dB")
fig

# %% [markdown]
# ## The six maps side by side
#
# The same maps with and without interference, on shared, fixed colour limits (white circles:
# CFAR detections).

# %%
signal_maps_figure(clean, hit)

# %% [markdown]
# ## Step 4 — detections and the noise floor per frame
#
# The noise floor per frame (left) and averaged — as power, then converted to dB — over the
# frames with the same number of active interferers (right).

# %%
noise_floor_figure(result)

# %%
snr = result["reference_snr_db"].values if "reference_snr_db" in result else None
counts = detections["n_detections"].values
for k, f in enumerate(result["frame"].values):
    ref = "" if snr is None else ", reference SNR " + ", ".join(f"{v:.1f} dB" for v in snr[k])
    print(
        f"frame {f}: {int(result['active_interferers'].values[k])} on, noise floor "
        f"{result['noise_floor_db'].values[k]:.1f} dB, {counts[k]} detections{ref}"
    )

# %% [markdown]
# The set-up seen from above, with the detections of the interfered frame coloured by SNR.

# %%
top_view_figure(setup, detections, frames=[hit.frame])

# %% [markdown]
# ## The same in the rerun viewer
#
# `radarlab view PATH` logs all of this to rerun, where the frames can be scrubbed. Inline,
# the viewer needs the notebook extra (`pip install 'radarlab[notebook]'`, i.e.
# `rerun-notebook`); without it this cell says so and writes nothing.

# %%
import importlib.util

import rerun as rr

from radarlab.viz.rerun import ViewOptions, default_blueprint, log_dataset

if importlib.util.find_spec("rerun_notebook") is None:
    print(
        "rerun_notebook is not installed: skipping the inline viewer "
        "(run `radarlab view PATH` for the native or web viewer)"
    )
else:
    rec = rr.RecordingStream("radarlab", recording_id="processing-chain-notebook")
    rec.notebook_show(width=1100, height=700)  # the widget shows what is logged from here on
    summary = log_dataset(rec, ds, session=setup, options=ViewOptions(max_frames=max_frames, config=config))
    rec.send_blueprint(default_blueprint(summary))
    print(summary.describe())
