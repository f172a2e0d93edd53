"""Bad inputs for every reader, made by mutating copies of the bundled sessions and the real
recordings (sources are never modified): truncations at random offsets, corrupted header
fields, claimed sizes up to 2**63, non-finite and impossible values, symlink loops and outputs
pointed at inputs. :func:`build_cases` writes them under a scratch folder and returns the
command lines to run (see ``_fuzz_driver.py``). The RNG is seeded: the cases are the same on
every run."""

from __future__ import annotations

import json
import re
import shutil
import struct
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
REALDATA = ROOT.parent / "shared" / "realdata"

#: values written into numeric fields: non-finite, zero, negative, huge, 2**63, not a number
BAD_NUMBERS = ["nan", "inf", "-inf", "0", "-1", "1e9", str(2**63), "1e308", "x", "1e-300"]
#: byte counts written into a DCA1000 packet header (48-bit field)
BAD_BYTE_COUNTS = [1 << 40, (1 << 48) - 1, 0, 1 << 33, 3, 1 << 47]


class Cases:
    """Collects ``{"id", "argv", "cwd", "expect"}``; ``expect`` is ``"any"`` (a correct read
    or one error line), ``"error"`` (must be refused) or ``"ok"`` (must read)."""

    def __init__(self, root: Path):
        self.root = root
        self.items: list[dict] = []

    def add(self, case_id: str, argv: list[str], expect: str = "any", **limits: int) -> None:
        """One case; ``limits`` may set ``fsize_mb`` (the largest file the case may write)."""
        self.items.append(
            {"id": case_id, "argv": [str(a) for a in argv], "cwd": str(self.root), "expect": expect, **limits}
        )

    def folder(self, name: str) -> Path:
        p = self.root / name
        p.mkdir(parents=True, exist_ok=True)
        return p


def _copy_session(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def _truncate_copy(src: Path, dst: Path, size: int) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    with open(src, "rb") as fh:
        dst.write_bytes(fh.read(size))
    return dst


def _sprayed(rng: np.random.Generator, src: Path, folder: Path, n: int, head_bytes: int = 1024) -> list[Path]:
    """``n`` copies of ``src`` with 8 random bytes written at a random offset: in the first
    ``head_bytes`` (header fields: sizes, counts, offsets) for the first half, anywhere after."""
    raw = src.read_bytes()
    out = []
    for k in range(n):
        limit = min(len(raw) - 8, head_bytes) if k < (n + 1) // 2 else len(raw) - 8
        at = int(rng.integers(0, max(1, limit)))
        buf = bytearray(raw)
        buf[at : at + 8] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
        p = folder / f"{src.stem}-spray{k}-{at}{src.suffix}"
        p.write_bytes(bytes(buf))
        out.append(p)
    return out


def _offsets(rng: np.random.Generator, size: int, n: int) -> list[int]:
    """``n`` truncation offsets: the edges (0, 1, size - 1) and random ones in between."""
    out = {0, 1, max(0, size - 1)}
    out |= {int(v) for v in rng.integers(2, max(3, size - 1), n)}
    return sorted(out)


# --- DCA1000 ---------------------------------------------------------------------------------
def dca1000_cases(c: Cases, rng: np.random.Generator) -> None:
    src = FIXTURES / "field-radar-a"
    bin_name = "adc_data_Raw_0.bin"
    size = (src / bin_name).stat().st_size
    for k, off in enumerate(_offsets(rng, size, 3)):
        s = _copy_session(src, c.root / f"dca-trunc-{k}")
        _truncate_copy(src / bin_name, s / bin_name, off)
        c.add(f"dca truncated at {off}", ["info", s / bin_name, "--config", s / "profile.cfg"])
        c.add(
            f"dca truncated at {off}, --partial",
            ["info", s / bin_name, "--config", s / "profile.cfg", "--partial"],
        )
    s = c.root / "dca-trunc-3"
    c.add(
        "ingest onto a full disk",
        ["ingest", s / bin_name, "--config", s / "profile.cfg", "-o", c.root / "full.nc"],
        expect="error",
        fsize_mb=1,
    )
    payload = 1456
    step = payload + 10
    for k, value in enumerate(BAD_BYTE_COUNTS):
        s = _copy_session(src, c.root / f"dca-bc-{k}")
        packet = int(rng.integers(1, 120))
        with open(s / bin_name, "r+b") as fh:
            fh.seek(packet * step + 4)
            fh.write(int(value).to_bytes(6, "little"))
        c.add(
            f"dca byte count {value} in packet {packet}",
            ["info", s / bin_name, "--config", s / "profile.cfg"],
        )
        if k < 2:
            c.add(f"dca ingest byte count {value}", ["ingest", s, "-o", c.root / f"dca-bc-{k}.nc"])
    s = _copy_session(src, c.root / "dca-seq")
    with open(s / bin_name, "r+b") as fh:
        fh.seek(7 * step)
        fh.write(struct.pack("<I", 0xFFFFFFFF))
    c.add("dca sequence number 2**32-1", ["info", s])
    # configuration fields
    cfg = (src / "profile.cfg").read_text()
    lines = {
        m.group(1): m.group(0)
        for m in re.finditer(r"^(profileCfg|chirpCfg|frameCfg|channelCfg|adcCfg|adcbufCfg) .*$", cfg, re.M)
    }
    picks = []
    for command, line in lines.items():
        n_fields = len(line.split()) - 1
        for field in range(n_fields):
            for value in BAD_NUMBERS:
                picks.append((command, field, value))
    chosen = rng.choice(len(picks), size=min(len(picks), 16), replace=False)
    for n, i in enumerate(sorted(chosen)):
        command, field, value = picks[int(i)]
        s = _copy_session(src, c.root / f"dca-cfg-{n}")
        parts = lines[command].split()
        parts[field + 1] = value
        (s / "profile.cfg").write_text(cfg.replace(lines[command], " ".join(parts)))
        c.add(f"cfg {command} field {field} = {value}", ["info", s / bin_name, "--config", s / "profile.cfg"])
    for n, line in enumerate(
        [
            "chirpCfg 0 1000000000 0 0 0 0 0 1",
            "frameCfg 0 0 1000000000 114 66.666667 1 0",
            "frameCfg 0 0 16 0 66.666667 1 0",
            "frameCfg 0 0 16 114 0 1 0",
            "profileCfg 0 76.889 8.52 0 18.88 0 0 26 0 4294967296 25000 0 0 30",
        ]
    ):
        s = _copy_session(src, c.root / f"dca-cfgx-{n}")
        key = line.split()[0]
        (s / "profile.cfg").write_text(cfg.replace(lines[key], line))
        c.add(f"cfg bomb {line}", ["info", s], expect="error" if n in (0, 1, 4) else "any")
    # a waveform that does not fit the data: 4 RX for a 1-RX file (refused, naming 1 RX), and
    # 512 samples for 472 (no single change fits: the partial frame is dropped with a warning)
    for n, (key, line) in enumerate(
        [("channelCfg", "channelCfg 15 1 0"), ("profileCfg", lines["profileCfg"].replace(" 472 ", " 512 "))]
    ):
        s = _copy_session(src, c.root / f"dca-misfit-{n}")
        (s / "profile.cfg").write_text(cfg.replace(lines[key], line))
        argv = ["info", s / bin_name, "--config", s / "profile.cfg"]
        c.add(f"waveform misfit {line}", argv, expect="error" if n == 0 else "any")
        c.add(f"waveform misfit {line}, --partial", [*argv, "--partial"], expect="ok" if n == 0 else "any")
    # an unrelated rollover file beside a small _Raw_0.bin
    s = _copy_session(src, c.root / "dca-rollover")
    (s / "adc_data_Raw_1.bin").write_bytes(rng.integers(0, 256, 300_000, dtype=np.uint8).tobytes())
    c.add("dca unrelated _Raw_1.bin", ["info", s / bin_name, "--config", s / "profile.cfg"], expect="error")
    s = c.folder("dca-rollover-plain")
    (s / "adc_data_Raw_0.bin").write_bytes(np.zeros(30208 * 2, np.int16).tobytes())
    (s / "adc_data_Raw_1.bin").write_bytes(rng.integers(0, 256, 30208 * 8, dtype=np.uint8).tobytes())
    shutil.copy(src / "profile.cfg", s / "profile.cfg")
    c.add("dca unrelated _Raw_1.bin, no packet headers", ["info", s / "adc_data_Raw_0.bin"], expect="error")
    # outputs onto inputs
    s = _copy_session(src, c.root / "dca-out")
    for target in ("session.toml", "profile.cfg", bin_name):
        c.add(f"ingest -o {target}", ["ingest", s, "-o", s / target], expect="error")
    c.add("ingest -o the session folder", ["ingest", s, "-o", s], expect="error")


# --- pcap ------------------------------------------------------------------------------------
def _pcap_payload_offsets(data: bytes) -> list[int]:
    """File offsets of the UDP payloads of a little-endian libpcap Ethernet/IPv4/UDP capture."""
    out, pos = [], 24
    while pos + 16 <= len(data):
        incl = struct.unpack_from("<I", data, pos + 8)[0]
        out.append(pos + 16 + 42)
        pos += 16 + incl
    return out


def pcap_cases(c: Cases, rng: np.random.Generator) -> None:
    base = REALDATA / "mmwave-capture-std" / "tests"
    pcap = base / "pcaps" / "test_one_frame.pcap"
    cfgs = sorted((base / "configs").glob("*.cfg"))
    if not pcap.exists() or not cfgs:
        return
    folder = c.folder("pcap")
    cfg = folder / "profile.cfg"
    shutil.copy(cfgs[0], cfg)
    data = pcap.read_bytes()
    c.add("pcap as recorded", ["info", pcap, "--config", cfg, "--partial"], expect="ok")
    for off in _offsets(rng, len(data), 4):
        p = _truncate_copy(pcap, folder / f"trunc-{off}.pcap", off)
        c.add(f"pcap truncated at {off}", ["info", p, "--config", cfg, "--partial"])
    payloads = _pcap_payload_offsets(data)
    for k, value in enumerate(BAD_BYTE_COUNTS):
        buf = bytearray(data)
        at = payloads[int(rng.integers(1, len(payloads)))]
        buf[at + 4 : at + 10] = int(value).to_bytes(6, "little")
        p = folder / f"bc-{k}.pcap"
        p.write_bytes(bytes(buf))
        c.add(f"pcap byte count {value}", ["info", p, "--config", cfg, "--partial"])
        if k == 0:
            c.add(
                "pcap ingest byte count 2**40",
                ["ingest", p, "--config", cfg, "--partial", "-o", folder / "bc.nc"],
            )
    for p in _sprayed(rng, pcap, folder, 4, head_bytes=200):
        c.add(f"pcap 8 noise bytes ({p.stem})", ["info", p, "--config", cfg, "--partial"])
    for k, field in enumerate((8, 12)):  # incl_len, orig_len of the third record
        buf = bytearray(data)
        rec = payloads[2] - 42 - 16
        buf[rec + field : rec + field + 4] = struct.pack("<I", 0xFFFFFFF0)
        p = folder / f"reclen-{k}.pcap"
        p.write_bytes(bytes(buf))
        c.add(f"pcap record length field {field} = 2**32-16", ["info", p, "--config", cfg, "--partial"])


# --- TI configuration scripts ----------------------------------------------------------------
def _small_bin(path: Path, n_bytes: int) -> Path:
    path.write_bytes(np.zeros(n_bytes // 2, np.int16).tobytes())
    return path


def lua_cases(c: Cases, rng: np.random.Generator) -> None:
    lua = REALDATA / "OpenRadar" / "scripts" / "1843_mmwavestudio_config.lua"
    if not lua.exists():
        return
    folder = c.folder("lua")
    data = _small_bin(folder / "adc_data.bin", 128 * 4 * 4 * 3 * 2)
    text = lua.read_text(errors="replace")
    c.add("lua as published", ["info", data, "--config", lua, "--partial"])
    subs = [
        ("ADC_SAMPLES = 128", 'ADC_SAMPLES = "x" * 1000 * 1000 * 1000'),
        ("ADC_SAMPLES = 128", "ADC_SAMPLES = 0/0"),
        ("ADC_SAMPLES = 128", "ADC_SAMPLES = 1/0"),
        ("ADC_SAMPLES = 128", "ADC_SAMPLES = 10^400"),
        ("ADC_SAMPLES = 128", "ADC_SAMPLES = 2^63"),
        ("CHIRP_LOOPS = 128", "CHIRP_LOOPS = 1000000000"),
        ("CHIRP_LOOPS = 128", "CHIRP_LOOPS = -5"),
        ("SAMPLE_RATE = 2500", "SAMPLE_RATE = 0"),
        ("FREQ_SLOPE = 60.012", "FREQ_SLOPE = 0/0"),
        ("PERIODICITY = 70", "PERIODICITY = 0"),
        ("END_CHIRP_TX = 2", "END_CHIRP_TX = 1000000000"),
        ("NUM_RX = 4", 'NUM_RX = "4" .. "4"'),
        ("START_FREQ = 77", "START_FREQ = (((((((((((((((((((((((((1)))))))))))))))))))))))))"),
    ]
    for k, (old, new) in enumerate(subs):
        p = folder / f"m{k}.lua"
        p.write_text(text.replace(old, new))
        c.add(f"lua {new}", ["info", data, "--config", p, "--partial"])


def json_cases(c: Cases, rng: np.random.Generator) -> None:
    folder = c.folder("json")
    data = _small_bin(folder / "adc_data.bin", 4096)
    a, b = folder / "a.setup.json", folder / "b.setup.json"
    a.write_text(json.dumps({"configUsed": "C:\\x\\b.setup.json"}))
    b.write_text(json.dumps({"configUsed": "C:\\x\\a.setup.json"}))
    c.add("setup.json cycle", ["info", data, "--config", a], expect="error")
    deep = folder / "deep.json"
    deep.write_text("[" * 100_000 + "]" * 100_000)
    c.add("json nested 1e5 deep", ["info", data, "--config", deep], expect="error")
    prof = {
        "startFreqConst_GHz": 77,
        "idleTimeConst_usec": 100,
        "adcStartTimeConst_usec": 6,
        "rampEndTime_usec": 60,
        "freqSlopeConst_MHz_usec": 30,
        "numAdcSamples": 256,
        "digOutSampleRate": 5000,
    }
    frame = {"chirpStartIdx": 0, "chirpEndIdx": 0, "numLoops": 16, "framePeriodicity_msec": 40}
    for k, (table, key, value) in enumerate(
        [
            ("p", "numAdcSamples", 1e12),
            ("p", "digOutSampleRate", 0),
            ("p", "freqSlopeConst_MHz_usec", float("nan")),
            ("f", "numLoops", 2**63),
            ("f", "chirpEndIdx", 10**9),
            ("f", "framePeriodicity_msec", float("inf")),
            ("p", "numAdcSamples", "lots"),
        ]
    ):
        pp, ff = dict(prof), dict(frame)
        (pp if table == "p" else ff)[key] = value
        doc = {
            "rlProfileCfg_t": pp,
            "rlFrameCfg_t": ff,
            "rlChirpCfg_t": {"chirpStartIdx": 0, "chirpEndIdx": 0, "txEnable": 1},
        }
        p = folder / f"m{k}.json"
        p.write_text(json.dumps(doc))
        c.add(f"json {key} = {value}", ["info", data, "--config", p, "--partial"])


# --- .npy cubes ------------------------------------------------------------------------------
NPY_CFG = """% OpenRadar doppler_example_1: 2 TX, 4 RX, 128 loops, 128 samples at 2500 ksps
channelCfg 15 3 0
adcCfg 2 1
adcbufCfg -1 0 1 1 1
profileCfg 0 77.4201 30 6 62 0 0 60 1 128 2500 0 0 30
chirpCfg 0 0 0 0 0 0 0 1
chirpCfg 1 1 0 0 0 0 0 2
frameCfg 0 1 128 1 50 1 0
"""


def npy_cases(c: Cases, rng: np.random.Generator) -> None:
    folder = c.folder("npy")
    cfg = folder / "openradar.cfg"
    cfg.write_text(NPY_CFG)
    src = REALDATA / "OpenRadar" / "assets" / "doppler_example_1.npy"
    if src.exists():
        c.add("npy OpenRadar cube", ["info", src, "--config", cfg], expect="ok")
        size = src.stat().st_size
        for off in _offsets(rng, size, 3):
            p = _truncate_copy(src, folder / f"trunc-{off}.npy", off)
            c.add(f"npy truncated at {off}", ["info", p, "--config", cfg])
            if off > 1000:
                c.add(
                    f"npy ingest truncated at {off}",
                    ["ingest", p, "--config", cfg, "-o", folder / f"t{off}.nc"],
                )
    (folder / "empty.npy").write_bytes(b"")
    c.add("npy zero-length", ["info", folder / "empty.npy", "--config", cfg], expect="error")
    c.add(
        "npy zero-length ingest",
        ["ingest", folder / "empty.npy", "--config", cfg, "-o", folder / "e.nc"],
        expect="error",
    )
    np.save(folder / "strings.npy", np.array([["a" * 128] * 128] * 4))
    c.add("npy string dtype", ["info", folder / "strings.npy", "--config", cfg], expect="error")
    np.save(folder / "objects.npy", np.zeros(3, complex))
    for k, shape in enumerate(["(4611686018427387904, 8, 128)", "(1099511627776, 8, 128)", "(-1, 8, 128)"]):
        arr = np.zeros((2, 8, 128), np.complex64)
        p = folder / f"claims-{k}.npy"
        np.save(p, arr)
        raw = p.read_bytes()
        header_end = raw.index(b"\n") + 1
        header = raw[10:header_end].decode("latin1").replace("(2, 8, 128)", shape)
        header = header.rstrip("\n").ljust(header_end - 10 - 1) + "\n"
        p.write_bytes(raw[:10] + header.encode("latin1")[: header_end - 10] + raw[header_end:])
        c.add(f"npy claims shape {shape}", ["info", p, "--config", cfg], expect="error")
    small = folder / "small.npy"
    np.save(small, (np.arange(4 * 8 * 128) % 97).reshape(4, 8, 128).astype(np.complex64))
    for p in _sprayed(rng, small, folder, 4, head_bytes=128):
        c.add(f"npy 8 noise bytes ({p.stem})", ["info", p, "--config", cfg])
    nan = np.zeros((128, 8, 128), np.complex64)  # the cube the configuration describes
    nan[0, 0, :5] = np.nan + 1j * np.inf
    np.save(folder / "nonfinite.npy", nan)
    c.add("npy non-finite samples", ["info", folder / "nonfinite.npy", "--config", cfg])


# --- CSV detection logs ----------------------------------------------------------------------
def csv_cases(c: Cases, rng: np.random.Generator) -> None:
    src = FIXTURES / "field-radar-b"
    text = (src / "detections.csv").read_text()
    lines = text.splitlines(keepends=True)
    size = len(text.encode())
    for k, off in enumerate(_offsets(rng, size, 3)):
        s = _copy_session(src, c.root / f"csv-trunc-{k}")
        _truncate_copy(src / "detections.csv", s / "detections.csv", off)
        c.add(f"csv truncated at {off}", ["info", s])
    s = _copy_session(src, c.root / "csv-cut-last")
    (s / "detections.csv").write_text("".join(lines[:-1]) + lines[-1][: len(lines[-1]) // 2])
    c.add("csv cut inside its last line", ["info", s])
    header = lines[0].rstrip("\n").split(",")
    for k, (column, value) in enumerate(
        [
            ("range", "inf"),
            ("range", "-inf"),
            ("snr", "inf"),
            ("range", "-50"),
            ("azimuth", "720"),
            ("range", "nan"),
            ("frame", "2000000000"),
            ("frame", str(2**63)),
            ("frame", "-5"),
            ("frame", "nan"),
            ("time", "inf"),
            ("time", "1e308"),
            ("velocity", "1e400"),
        ]
    ):
        s = _copy_session(src, c.root / f"csv-val-{k}")
        row = int(rng.integers(1, len(lines) - 1))
        fields = lines[row].rstrip("\n").split(",")
        fields[header.index(column)] = value
        new = [*lines[:row], ",".join(fields) + "\n", *lines[row + 1 :]]
        (s / "detections.csv").write_text("".join(new))
        c.add(f"csv row {row} {column} = {value}", ["info", s])
        if k in (0, 3):
            c.add(f"csv ingest row {row} {column} = {value}", ["ingest", s, "-o", c.root / f"csv-val-{k}.nc"])
    s = _copy_session(src, c.root / "csv-last-frame")
    last = lines[-1].rstrip("\n").split(",")
    last[header.index("frame")] = "2000000000"
    (s / "detections.csv").write_text("".join(lines[:-1]) + ",".join(last) + "\n")
    c.add("csv last frame number 2e9 with all_frames", ["info", s], expect="error")
    src_txt = REALDATA / "OpenRadar" / "assets" / "frame.txt"
    if src_txt.exists():
        c.add("OpenRadar complex .txt cube", ["info", src_txt], expect="error")


# --- radarlab HDF5 / netCDF ------------------------------------------------------------------
def hdf5_cases(c: Cases, rng: np.random.Generator) -> None:
    import h5py

    folder = c.folder("h5")
    p = folder / "tagged.h5"
    with h5py.File(p, "w") as f:
        f.attrs["radarlab_format"] = "radarlab-dataset-1"
        f.create_dataset("adc", data=np.zeros((2, 2), np.float32))
    c.add("hdf5 tagged radarlab without coords", ["info", p], expect="error")
    p = folder / "bigcoord.h5"
    with h5py.File(p, "w") as f:
        f.attrs["radarlab_format"] = "radarlab-dataset-1"
        f.attrs["radarlab_coords"] = json.dumps(["frame"])
        d = f.create_dataset("frame", shape=(600_000_000,), dtype=np.int64, chunks=(1 << 20,))
        d.attrs["radarlab_dims"] = json.dumps(["frame"])
    c.add("hdf5 declares a 600 M-element coordinate", ["info", p])
    p = folder / "baddims.h5"
    with h5py.File(p, "w") as f:
        f.attrs["radarlab_format"] = "radarlab-dataset-1"
        f.attrs["radarlab_coords"] = "not json"
        f.create_dataset("x", data=np.zeros(3)).attrs["radarlab_dims"] = "[1, 2"
    c.add("hdf5 radarlab attributes not JSON", ["info", p], expect="error")
    p = folder / "table.h5"
    with h5py.File(p, "w") as f:
        g = f.create_group("dets")
        for name in ("frame", "range_m", "azimuth_deg", "velocity_mps", "snr_db"):
            g.create_dataset(name, shape=(10**12,), dtype=np.float64, chunks=(1 << 16,))
    c.add("hdf5 table claiming 1e12 rows", ["info", p], expect="error")
    p = folder / "small-table.h5"
    with h5py.File(p, "w") as f:
        g = f.create_group("dets")
        for name in ("frame", "range_m", "azimuth_deg", "velocity_mps", "snr_db"):
            g.create_dataset(
                name, data=np.arange(20, dtype=np.float64) // 4 if name == "frame" else np.full(20, 3.0)
            )
    c.add("hdf5 small detection table", ["info", p], expect="ok")
    raw = p.read_bytes()
    for off in _offsets(rng, len(raw), 3):
        q = _truncate_copy(p, folder / f"table-t{off}.h5", off)
        c.add(f"hdf5 table truncated at {off}", ["info", q])
    for q in _sprayed(rng, p, folder, 4, head_bytes=4096):
        c.add(f"hdf5 table 8 noise bytes ({q.stem})", ["info", q])
    (folder / "empty.h5").write_bytes(b"")
    c.add("hdf5 zero-length", ["info", folder / "empty.h5"], expect="error")
    # a netCDF written by radarlab (here, in-process), then truncated and sprayed with noise
    from ingest import open_recording
    from radarlab.io import write_netcdf

    nc = write_netcdf(open_recording(FIXTURES / "anechoic-radar-b"), folder / "det.nc")
    c.add("netCDF as written", ["info", nc], expect="ok")
    adc = xr_adc_with_nan(folder / "nan-adc.nc")
    c.add("netCDF ADC with NaN samples", ["info", adc], expect="ok")
    netcdf_truncations(c, rng, nc)


def xr_adc_with_nan(path: Path) -> Path:
    """A radarlab ADC netCDF whose first frame holds NaN and Inf samples."""
    from ingest.npycube import open_npy_cube
    from ingest.tiprofile import read_waveform_config
    from radarlab.io import write_netcdf

    cfg = path.with_suffix(".cfg")
    cfg.write_text(NPY_CFG)
    cube = np.ones((2, 8, 128), np.complex64)
    cube[0, 0, :4] = np.nan
    cube[1, 2, 5] = np.inf
    npy = path.with_suffix(".npy")
    np.save(npy, cube)
    wf, _ = read_waveform_config(cfg)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = open_npy_cube([npy], waveform=wf).load()
    return write_netcdf(ds, path)


def netcdf_truncations(c: Cases, rng: np.random.Generator, nc: Path) -> None:
    size = nc.stat().st_size
    for off in _offsets(rng, size, 4):
        p = _truncate_copy(nc, nc.parent / f"trunc-{off}.nc", off)
        c.add(f"netCDF truncated at {off}", ["info", p])
        buf = bytearray(nc.read_bytes())
        at = int(rng.integers(0, size - 8))
        buf[at : at + 8] = rng.integers(0, 256, 8, dtype=np.uint8).tobytes()
        q = nc.parent / f"noise-{at}.nc"
        q.write_bytes(bytes(buf))
        c.add(f"netCDF 8 noise bytes at {at}", ["info", q])


# --- MDF4, ROS bags, MATLAB ------------------------------------------------------------------
MDF_MAP = '{"range_m": "range", "azimuth_deg": "azimuth"}'


def mdf4_cases(c: Cases, rng: np.random.Generator) -> None:
    from asammdf import MDF, Signal

    folder = c.folder("mdf")
    t = 0.05 * np.arange(40)
    sigs = [
        Signal(np.arange(40, dtype=np.uint32), t, name="frame"),
        Signal(rng.uniform(1, 60, 40), t, name="range", unit="m"),
        Signal(rng.uniform(-60, 60, 40), t, name="azimuth", unit="deg"),
        Signal(rng.uniform(-5, 5, 40), t, name="velocity", unit="m/s"),
        Signal(rng.uniform(10, 30, 40), t, name="snr", unit="dB"),
    ]
    mdf = MDF(version="4.10")
    mdf.append(sigs)
    good = folder / "log.mf4"
    mdf.save(good, overwrite=True)
    session = folder / "session"
    session.mkdir()
    toml = (
        'name = "mdf"\nradar = "B"\n[recording]\nformat = "mdf4"\nfiles = ["log.mf4"]\nframe_column = "frame"\n'
        '[recording.columns]\nrange_m = "range"\nazimuth_deg = "azimuth"\nvelocity_mps = "velocity"\nsnr_db = "snr"\n'
    )
    shutil.copy(good, session / "log.mf4")
    (session / "session.toml").write_text(toml)
    c.add("mdf4 log", ["info", session / "session.toml"], expect="ok")
    size = good.stat().st_size
    for off in _offsets(rng, size, 4):
        s = folder / f"t{off}"
        s.mkdir()
        _truncate_copy(good, s / "log.mf4", off)
        (s / "session.toml").write_text(toml)
        c.add(f"mdf4 truncated at {off}", ["info", s / "session.toml"])
    for k, p in enumerate(_sprayed(rng, good, folder, 6)):
        s = folder / f"spray{k}"
        s.mkdir()
        shutil.copy(p, s / "log.mf4")
        (s / "session.toml").write_text(toml)
        c.add(f"mdf4 8 noise bytes ({p.stem})", ["info", s / "session.toml"])


def rosbag_cases(c: Cases, rng: np.random.Generator) -> None:
    src = REALDATA / "rio" / "demo_datasets" / "ekf_rio" / "ti_mmwave_rospkg_demo.bag"
    if not src.exists():
        return
    folder = c.folder("bag")
    data = src.read_bytes()
    for off in [int(rng.integers(1000, len(data) - 1)), 13]:
        p = folder / f"trunc-{off}.bag"
        p.write_bytes(data[:off])
        c.add(f"rosbag truncated at {off}", ["info", p])
    for k in range(2):
        buf = bytearray(data)
        at = int(rng.integers(4096, len(data) - 4096))
        buf[at : at + 64] = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
        p = folder / f"noise-{k}.bag"
        p.write_bytes(bytes(buf))
        c.add(f"rosbag 64 noise bytes at {at}", ["info", p])


def mat_cases(c: Cases, rng: np.random.Generator) -> None:
    from scipy.io import savemat

    folder = c.folder("mat")
    (folder / "empty.mat").write_bytes(b"")
    c.add("mat zero-length", ["info", folder / "empty.mat"], expect="error")
    good = folder / "cols.mat"
    n = 30
    savemat(
        good,
        {
            "frame": np.repeat(np.arange(10), 3).reshape(-1, 1).astype(float),
            "range_m": rng.uniform(1, 60, n).reshape(-1, 1),
            "azimuth_deg": rng.uniform(-60, 60, n).reshape(-1, 1),
            "velocity_mps": rng.uniform(-5, 5, n).reshape(-1, 1),
            "snr_db": rng.uniform(10, 30, n).reshape(-1, 1),
        },
    )
    c.add("mat column vectors", ["info", good], expect="ok")
    size = good.stat().st_size
    for off in _offsets(rng, size, 3):
        p = _truncate_copy(good, folder / f"t{off}.mat", off)
        c.add(f"mat truncated at {off}", ["info", p])
    for p in _sprayed(rng, good, folder, 4, head_bytes=256):
        c.add(f"mat 8 noise bytes ({p.stem})", ["info", p])
    # a cell per frame with a header row, as AWR1642 recorders write it
    cells = np.empty((5, 1), dtype=object)
    for f in range(5):
        rows = np.empty((4, 4), dtype=object)
        rows[0] = ["range_m", "azimuth_deg", "velocity_mps", "snr_db"]
        for r in range(1, 4):
            rows[r] = [
                float(rng.uniform(1, 60)),
                float(rng.uniform(-60, 60)),
                float(rng.uniform(-5, 5)),
                20.0,
            ]
        cells[f, 0] = rows
    savemat(folder / "cells.mat", {"detections": cells})
    c.add("mat cell array per frame with a header row", ["info", folder / "cells.mat"], expect="ok")
    bad_cells = np.empty((2, 1), dtype=object)
    bad_cells[0, 0] = np.array([["x", "y"], ["a", "b"]], dtype=object)
    bad_cells[1, 0] = np.array([["x", "y"], ["c", "d"]], dtype=object)
    savemat(folder / "badcells.mat", {"detections": bad_cells})
    c.add("mat cell array of text only", ["info", folder / "badcells.mat"], expect="error")
    import h5py

    big = folder / "claims.mat"
    with h5py.File(big, "w", userblock_size=512) as f:
        for name in ("frame", "range_m", "azimuth_deg", "velocity_mps", "snr_db"):
            d = f.create_dataset(name, shape=(1, 10**11), dtype=np.float64, chunks=(1, 1 << 16))
            d.attrs["MATLAB_class"] = np.bytes_("double")
    with open(big, "r+b") as fh:
        fh.write(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema 1.00 .")
    c.add("mat v7.3 claiming 1e11 values per column", ["info", big], expect="error")


# --- MMWCAS cascade --------------------------------------------------------------------------
def mmwcas_cases(c: Cases, rng: np.random.Generator) -> None:
    from ingest.dca1000_writer import write_mmwcas

    cfg_text = (
        "channelCfg 15 7 0\nadcCfg 2 1\nadcbufCfg -1 0 1 1 1\n"
        "profileCfg 0 77 10 5 40 0 0 30 1 32 10000 0 0 30\n"
        "chirpCfg 0 0 0 0 0 0 0 1\nchirpCfg 1 1 0 0 0 0 0 2\nchirpCfg 2 2 0 0 0 0 0 4\n"
        "frameCfg 0 2 4 3 66 1 0\n"
    )
    folder = c.folder("cas")
    cube = np.zeros((3, 4, 48, 32), complex)
    write_mmwcas(folder / "good", cube, n_tx=3, frame_period_us=66_000)
    # the cascade's waveform: 16 RX across 4 devices; a session would state it
    (folder / "cas.json").write_text("{}")
    wf = (
        'name = "cas"\nradar = "A"\n[recording]\nformat = "mmwcas"\nfiles = ["."]\n'
        "[waveform]\ncarrier_hz = 77e9\nslope_hz_per_s = 30e12\nsample_rate_hz = 10e6\nn_samples = 32\n"
        "chirp_duration_s = 10e-6\npri_s = 20e-6\nn_chirps = 12\nframe_rate_hz = 15.0\nn_rx = 16\nn_tx = 3\n"
    )
    del cfg_text
    for name in ("good", "repeat", "trunc", "huge"):
        d = folder / name
        if name != "good":
            shutil.copytree(folder / "good", d)
        (d / "session.toml").write_text(wf)
    from ingest.mmwcas import _IDX_HEADER, _IDX_RECORD

    idx = folder / "repeat" / "master_0000_idx.bin"
    raw = idx.read_bytes()
    recs = np.frombuffer(raw, _IDX_RECORD, offset=_IDX_HEADER.itemsize).copy()
    recs["offset"][1] = recs["offset"][0]  # frame 1 read from frame 0's bytes
    idx.write_bytes(raw[: _IDX_HEADER.itemsize] + recs.tobytes())
    data = folder / "trunc" / "slave2_0000_data.bin"
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 3])
    idx = folder / "huge" / "master_0000_idx.bin"
    raw = bytearray(idx.read_bytes())
    raw[12:16] = struct.pack("<I", 0xFFFFFFFF)
    idx.write_bytes(bytes(raw))
    c.add("mmwcas as written", ["info", folder / "good"], expect="ok")
    c.add("mmwcas repeated frame offsets", ["info", folder / "repeat"], expect="error")
    c.add("mmwcas truncated slave file", ["info", folder / "trunc"])
    c.add("mmwcas index claims 2**32-1 frames", ["info", folder / "huge"], expect="error")


# --- symlink loops ---------------------------------------------------------------------------
def symlink_cases(c: Cases, rng: np.random.Generator) -> None:
    folder = c.folder("links")
    (folder / "a.bin").symlink_to(folder / "b.bin")
    (folder / "b.bin").symlink_to(folder / "a.bin")
    (folder / "self.csv").symlink_to(folder / "self.csv")
    s = _copy_session(FIXTURES / "field-radar-b", folder / "session")
    (s / "detections.csv").unlink()
    (s / "detections.csv").symlink_to(s / "detections.csv")
    (folder / "loopdir").symlink_to(folder / "loopdir")
    for p in ("a.bin", "self.csv", "session", "loopdir"):
        c.add(f"symlink loop {p}", ["info", folder / p], expect="error")
    c.add(
        "ingest onto a symlink loop",
        ["ingest", FIXTURES / "anechoic-radar-b", "-o", folder / "a.bin"],
        expect="error",
    )


BUILDERS = (
    dca1000_cases,
    pcap_cases,
    lua_cases,
    json_cases,
    npy_cases,
    csv_cases,
    hdf5_cases,
    mdf4_cases,
    rosbag_cases,
    mat_cases,
    mmwcas_cases,
    symlink_cases,
)


def build_cases(root: Path, seed: int = 20261216) -> list[dict]:
    """Every case of every builder, written under ``root``."""
    rng = np.random.default_rng(seed)
    c = Cases(root)
    for builder in BUILDERS:
        builder(c, rng)
    return c.items
