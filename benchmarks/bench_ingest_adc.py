"""Benchmark: DCA1000 decode throughput and ingest + range FFT, against baselines measured in
the same run.

1. decode: complex samples per second from the raw file into complex64 with radarlab's reader
   (memory map + one strided int16 -> float32 copy per frame block), against a plain memory
   copy of the same file (memory map -> numpy copy), for each layout scheme;
2. end to end: open + decode + Hann-windowed range FFT + mean power per bin, radarlab
   (lazy reader, frame blocks, ``scipy.fft`` with 2 workers) against the straightforward
   ``np.fromfile`` + reshape + complex arithmetic + ``np.fft.fft`` version; the two spectra are
   checked to agree.

Rows (``BENCH-ROW``, see ``_common.py``), all reported only (no issue states a target for
them): per layout scheme the decode time over the memory-copy time of the same bytes (x) and
the decode rate (M complex samples/s), the memory copy's rate, and the end-to-end speed-up
(numpy time / radarlab time). Times are the best of ``--repeat`` runs.

Run: ``python benchmarks/bench_ingest_adc.py [--mib 128] [--repeat 3]``. The default capture is
128 MiB (it was 256): the numpy baseline holds the capture as complex128 about three times
over (~3 GiB at 256 MiB) and a run took ~100 s on this shared machine; 128 MiB is still far
beyond every cache and takes about half of that.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.fft

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Row, emit  # noqa: E402

from ingest.dca1000 import open_dca1000  # noqa: E402
from ingest.dca1000_writer import write_dca1000  # noqa: E402
from radarlab.waveform import Waveform  # noqa: E402

N_CHIRPS, N_RX, N_SAMPLES = 128, 4, 256


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _make(path: Path, n_frames: int, scheme: str) -> None:
    rng = np.random.default_rng(0)
    block = 16
    with open(path, "wb") as fh:
        for f0 in range(0, n_frames, block):
            nf = min(block, n_frames - f0)
            shape = (nf, N_CHIRPS, N_RX, N_SAMPLES)
            tone = np.exp(2j * np.pi * 26 * np.arange(N_SAMPLES) / N_SAMPLES) * 3000
            cube = np.round(tone + rng.normal(0, 30, shape) + 1j * rng.normal(0, 30, shape))
            tmp = path.with_suffix(".part")
            write_dca1000(tmp, cube, scheme=scheme)
            fh.write(tmp.read_bytes())
            tmp.unlink()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mib", type=int, default=128, help="size of the generated capture, MiB")
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    frame_bytes = N_CHIRPS * N_RX * N_SAMPLES * 4
    n_frames = max(8, args.mib * 2**20 // frame_bytes)
    n_complex = n_frames * N_CHIRPS * N_RX * N_SAMPLES
    wf = Waveform(
        carrier_hz=77e9,
        slope_hz_per_s=30e12,
        sample_rate_hz=10e6,
        n_samples=N_SAMPLES,
        chirp_duration_s=30e-6,
        pri_s=40e-6,
        n_chirps=N_CHIRPS,
        frame_rate_hz=10.0,
        n_rx=N_RX,
    )
    print(
        f"capture: {n_frames} frames x {N_CHIRPS} chirps x {N_RX} RX x {N_SAMPLES} samples = "
        f"{n_complex / 1e6:.1f} M complex samples, {n_frames * frame_bytes / 2**20:.0f} MiB; "
        f"{os.cpu_count()} CPUs"
    )
    rows: list[Row] = []
    size = f"{n_frames * frame_bytes / 2**20:.0f} MiB"
    with tempfile.TemporaryDirectory() as tmp:
        for scheme in ("two_lane", "four_lane", "iq_pairs"):
            path = Path(tmp) / f"{scheme}.bin"
            _make(path, n_frames, scheme)
            mm = np.memmap(path, dtype=np.uint8, mode="r")
            copy_s = _best(lambda mm=mm: np.array(mm, copy=True), args.repeat)
            ds = open_dca1000([path], waveform=wf, options={"layout": {"scheme": scheme}})
            reader = ds["adc"].variable._data.array.reader
            block = 32

            def decode(reader=reader, block=block):
                for f0 in range(0, n_frames, block):
                    reader.read_frames(f0, min(n_frames, f0 + block))

            dec_s = _best(decode, args.repeat)
            print(
                f"decode {scheme:9s}: {n_complex / dec_s / 1e6:7.1f} M complex/s into complex64 "
                f"({dec_s:.3f} s); memory copy {n_complex / copy_s / 1e6:7.1f} M complex-equivalent/s "
                f"({copy_s:.3f} s); decode/copy time {dec_s / copy_s:.2f}x"
            )
            rows += [
                Row(
                    f"decode {scheme} / memory copy",
                    dec_s / copy_s,
                    "x",
                    None,
                    f"time ratio, same {size}",
                    headline=scheme == "two_lane",
                ),
                Row(f"decode {scheme}", n_complex / dec_s / 1e6, "M complex/s", None, "into complex64"),
            ]
            if scheme == "two_lane":
                rows.append(
                    Row("memory copy", n_complex / copy_s / 1e6, "M complex/s", None, "memmap -> numpy")
                )
            del mm

        path = Path(tmp) / "two_lane.bin"
        window = np.hanning(N_SAMPLES)

        def baseline() -> np.ndarray:
            raw = np.fromfile(path, dtype=np.int16)
            groups = raw.reshape(-1, 4)
            iq = np.empty((groups.shape[0], 2), complex)
            iq[:, 0] = groups[:, 0] + 1j * groups[:, 2]
            iq[:, 1] = groups[:, 1] + 1j * groups[:, 3]
            cube = iq.reshape(n_frames, N_CHIRPS, N_RX, N_SAMPLES)
            spec = np.fft.fft(cube * window, axis=-1)
            return (np.abs(spec) ** 2).mean(axis=(0, 1, 2))

        w32 = window.astype(np.float32)

        def radarlab_path() -> np.ndarray:
            ds = open_dca1000([path], waveform=wf)
            reader = ds["adc"].variable._data.array.reader
            acc = np.zeros(N_SAMPLES, np.float64)
            block = 16
            for f0 in range(0, n_frames, block):
                x = reader.read_frames(f0, min(n_frames, f0 + block))
                x *= w32
                spec = scipy.fft.fft(x, axis=-1, workers=2, overwrite_x=True)
                acc += (spec.real**2 + spec.imag**2).sum(axis=(0, 1, 2), dtype=np.float64)
            return acc / (n_frames * N_CHIRPS * N_RX)

        ref = baseline()
        got = radarlab_path()
        np.testing.assert_allclose(got, ref, rtol=1e-3)
        assert int(np.argmax(ref)) == 26
        base_s = _best(baseline, args.repeat)
        ours_s = _best(radarlab_path, args.repeat)
        print(
            f"ingest + range FFT: radarlab {ours_s:.3f} s ({n_complex / ours_s / 1e6:.1f} M complex/s), "
            f"np.fromfile + reshape + np.fft {base_s:.3f} s ({n_complex / base_s / 1e6:.1f} M complex/s): "
            f"speed-up {base_s / ours_s:.2f}x (spectra agree to 1e-3, tone at bin 26)"
        )
        rows.append(
            Row(
                "numpy / radarlab, ingest + range FFT",
                base_s / ours_s,
                "x",
                None,
                f"np.fromfile + np.fft baseline, {size} two_lane",
                headline=True,
            )
        )
    emit(rows)


if __name__ == "__main__":
    main()
