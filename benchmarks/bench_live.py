"""Benchmark: the live monitor on this machine.

1. reception: the highest DCA1000 stream rate received with zero loss on loopback. A sender
   in another process (the card is not in our interpreter either) replays a synthetic stream
   of 1456-byte payloads, paced at each rate in turn, into :class:`DcaReceiver` writing the
   capture to disk; loss = sequence gaps + packets never received. "max" is unpaced (as fast
   as one Python sender can go), which bounds what this benchmark can show;
2. the chain: frames per second of :func:`radarlab.chain.pipeline.process` on frames of the
   bundled profile (472 samples x 16 chirps x 1 RX, 15 frames/s) and of the issue's reference
   xWR capture (256 samples x 128 chirps x 4 RX, 30 frames/s), one frame per call and 8 per
   call (the live monitor batches the frames waiting), against the radar's frame rate.

Rows (``BENCH-ROW``, see ``_common.py``): the highest zero-loss rate (the lowest rate actually
sent, over the trials, at the highest paced rate that lost nothing in any trial; 0 if none), MB/s
of payload, target ``>= 100`` (issue 19: the DCA1000's gigabit line rate, about 100 MB/s); that
rate over the unpaced sender's (the most this benchmark can show, measured in the same run);
and the chain's frames per second over the radar's frame rate for each profile and batch
(reported only: the monitor processes every N-th frame when it falls behind, and says so).

Run: ``python benchmarks/bench_live.py [--mib 64] [--rates 50,100,120,150,200,max] [--trials 3]``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import Row, emit  # noqa: E402

from ingest.dca1000_udp import DcaReceiver, RawCaptureWriter  # noqa: E402
from ingest.replay import ReplaySource, replay  # noqa: E402
from radarlab.chain.pipeline import process  # noqa: E402
from radarlab.datasets import adc_dataset  # noqa: E402
from radarlab.waveform import Waveform  # noqa: E402

PAYLOAD = 1456


def _source(n_bytes: int) -> ReplaySource:
    n = n_bytes // PAYLOAD
    rng = np.random.default_rng(1)
    data = rng.integers(0, 256, n * PAYLOAD, dtype=np.uint8).tobytes()
    payloads = [data[i * PAYLOAD : (i + 1) * PAYLOAD] for i in range(n)]
    bc = np.arange(n, dtype=np.int64) * PAYLOAD
    return ReplaySource(np.arange(1, n + 1), bc, payloads, None, None, None, Path("synthetic"), "bench")


def _send(port: int, n_bytes: int, rate_mb_s: float | None, out: mp.Queue) -> None:
    src = _source(n_bytes)
    rep = replay(src, ("127.0.0.1", port), rate=None if rate_mb_s is None else 1.0,
                 bytes_per_s=None if rate_mb_s is None else rate_mb_s * 1e6)  # fmt: skip
    out.put((rep.sent, rep.elapsed_s))


def reception(n_bytes: int, rates: list[float | None], folder: Path, trials: int) -> list[dict]:
    rows = []
    for rate in [r for r in rates for _ in range(trials)]:
        writer = RawCaptureWriter(folder / "adc_data_Raw_0.bin")
        rx = DcaReceiver(writer, port=0, idle_stop_s=1.0).start()
        q: mp.Queue = mp.Queue()
        proc = mp.Process(target=_send, args=(rx.address[1], n_bytes, rate, q))
        proc.start()
        sent, elapsed = q.get(timeout=600)
        proc.join(60)
        rx.wait(30)
        st = rx.stop()
        got = rx.ledger.packets
        lost = sent - got
        rows.append(
            {
                "rate": "max" if rate is None else f"{rate:g} MB/s",
                "sent_MB_s": sent * PAYLOAD / elapsed / 1e6,
                "sent": sent,
                "received": got,
                "lost": lost,
                "gaps": rx.ledger.lost_packets,
                "stopped_by": st.stopped_by,
                "rcvbuf": rx.rcvbuf_bytes,
            }
        )
        print(
            f"  {rows[-1]['rate']:>10}: sent {rows[-1]['sent_MB_s']:7.1f} MB/s, "
            f"{sent} packets, received {got}, lost {lost}",
            flush=True,
        )
    return rows


def chain_rate(
    n_samples: int, n_chirps: int, n_rx: int, frame_rate_hz: float, batch: int, repeat: int
) -> float:
    wf = Waveform(
        carrier_hz=77e9, slope_hz_per_s=30e12, sample_rate_hz=10e6, n_samples=n_samples,
        chirp_duration_s=n_samples / 10e6 + 5e-6, pri_s=n_samples / 10e6 + 10e-6,
        n_chirps=n_chirps, frame_rate_hz=frame_rate_hz, n_rx=n_rx, n_tx=1,
    )  # fmt: skip
    rng = np.random.default_rng(2)
    shape = (batch, n_chirps, n_rx, n_samples)
    cube = (rng.normal(0, 30, shape) + 1j * rng.normal(0, 30, shape)).astype(np.complex64)
    ds = adc_dataset(cube, wf, frame=np.arange(batch))
    process(ds, target_ranges_m=[10.0])  # warm up
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        process(ds, target_ranges_m=[10.0])
        best = min(best, time.perf_counter() - t0)
    return batch / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mib", type=int, default=64, help="stream size per rate, MiB")
    ap.add_argument("--rates", default="50,100,120,150,200,max", help="MB/s of payload, comma-separated")
    ap.add_argument("--repeat", type=int, default=3, help="chain timing runs (best kept)")
    ap.add_argument("--trials", type=int, default=3, help="reception runs per rate")
    args = ap.parse_args()
    rates = [None if r.strip() == "max" else float(r) for r in args.rates.split(",")]
    print(f"reception on loopback, {args.mib} MiB per rate, 1456-byte payloads:")
    with tempfile.TemporaryDirectory(prefix="bench-live-") as tmp:
        rows = reception(args.mib << 20, rates, Path(tmp), args.trials)
    # a rate counts as zero-loss only when every trial at it lost nothing
    by_rate: dict[str, list[dict]] = {}
    for r in rows:
        by_rate.setdefault(r["rate"], []).append(r)
    clean = {k: v for k, v in by_rate.items() if all(r["lost"] == 0 and r["gaps"] == 0 for r in v)}
    low = 0.0
    if clean:
        k = max(clean, key=lambda k: min(r["sent_MB_s"] for r in clean[k]))
        low = min(r["sent_MB_s"] for r in clean[k])
        print(f"highest zero-loss rate (all {args.trials} trials): {low:.1f} MB/s of payload ({k})")
    else:
        print("no rate was received without loss in every trial")
    rows = [
        Row(
            "highest zero-loss rate",
            low,
            "MB/s",
            ">= 100",
            f"payload on loopback, {args.mib} MiB per trial, {args.trials} trials per rate",
        )
    ]
    if "max" in by_rate:
        unpaced = statistics.median(r["sent_MB_s"] for r in by_rate["max"])
        rows.append(
            Row("zero-loss rate / unpaced sender rate", low / unpaced, "x", None, "one Python sender")
        )
    print("chain (radarlab.chain.pipeline.process, best of runs):")
    for name, (s, c, r, fr) in {
        "bundled profile 472x16x1 @ 15 Hz": (472, 16, 1, 15.0),
        "xWR 256x128x4 @ 30 Hz": (256, 128, 4, 30.0),
    }.items():
        for batch in (1, 8):
            fps = chain_rate(s, c, r, fr, batch, args.repeat)
            print(
                f"  {name}, {batch} frame(s) per call: {fps:7.1f} frames/s ({fps / fr:.1f}x the radar's rate)"
            )
            metric = f"chain frames/s / radar frame rate, {name}, {batch} per call"
            rows.append(Row(metric, fps / fr, "x", headline=batch > 1))
    emit(rows)


if __name__ == "__main__":
    main()
