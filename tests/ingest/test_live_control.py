"""Hardware control against fakes: the DCA1000 configuration port (a UDP responder on
127.0.0.1) gets the documented packets byte for byte; the radar's CLI (a fake mmWave SDK on a
pseudo-terminal) gets the profile's lines, then sensorStart; refusals and silence are one-line
errors naming the command or the profile line."""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from ingest.dca1000_control import DcaControl, FakeDca, FpgaConfig, command_packet, parse_command
from ingest.radar_serial import RadarCli, profile_commands
from radarlab.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
PROFILE = ROOT / "fixtures" / "field-radar-a" / "profile.cfg"


def test_command_packets_are_the_documented_bytes():
    assert command_packet(0x09).hex() == "5aa509000000aaee"  # SYSTEM_CONNECT
    assert command_packet(0x05).hex() == "5aa505000000aaee"  # RECORD_START
    assert command_packet(0x06).hex() == "5aa506000000aaee"  # RECORD_STOP
    cfg = FpgaConfig()
    assert command_packet(0x03, cfg.fpga_data()).hex() == "5aa50300060001010102031eaaee"
    # 1472-byte packets, 25 us = 3125 ticks of 8 ns
    assert command_packet(0x0B, cfg.packet_data()).hex() == "5aa50b000600c005350c0000aaee"
    assert parse_command(bytes.fromhex("5aa50b000600c005350c0000aaee")) == (
        0x0B,
        bytes.fromhex("c005350c0000"),
    )
    with pytest.raises(ValueError):
        parse_command(bytes.fromhex("5aa50b000600c005350c0000aaef"))


def test_configure_and_record_against_a_fake_card():
    with FakeDca(version=0x0203) as fake:
        ctl = DcaControl(fake.address)
        try:
            assert ctl.configure() == 0x0203
            ctl.start_record()
            ctl.stop_record()
        finally:
            ctl.close()
    assert [name for name, _ in fake.received] == [
        "SYSTEM_CONNECT",
        "READ_FPGA_VERSION",
        "CONFIG_FPGA_GEN",
        "CONFIG_PACKET_DATA",
        "RECORD_START",
        "RECORD_STOP",
    ]
    assert fake.received[2][1] == bytes([1, 1, 1, 2, 3, 30])


def test_a_refusal_and_silence_are_one_line_errors():
    with FakeDca(fail={"CONFIG_FPGA_GEN": 1}, silent={"RECORD_START"}) as fake:
        ctl = DcaControl(fake.address, timeout_s=0.2)
        try:
            with pytest.raises(InputError, match=r"refused CONFIG_FPGA_GEN \(status 1\)"):
                ctl.configure()
            with pytest.raises(InputError, match="did not answer RECORD_START") as err:
                ctl.start_record()
            assert "\n" not in str(err.value)
        finally:
            ctl.close()


class FakeSdk:
    """An mmWave SDK demo CLI on the master side of a pseudo-terminal."""

    KNOWN = {
        "sensorStop", "flushCfg", "dfeDataOutputMode", "channelCfg", "adcCfg", "adcbufCfg",
        "profileCfg", "chirpCfg", "frameCfg", "lvdsStreamCfg", "sensorStart",
    }  # fmt: skip

    def __init__(self):
        self.master, self.slave = os.openpty()
        self.lines: list[str] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @property
    def device(self) -> str:
        return os.ttyname(self.slave)

    def _run(self):
        import select

        buf = b""
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self.master, 1024)
            except OSError:
                return
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                line = raw.decode().strip()
                self.lines.append(line)
                word = line.split()[0] if line else ""
                if word in self.KNOWN:
                    reply = f"{line}\r\nDone\r\nmmwDemo:/>"
                else:
                    reply = f"{line}\r\n'{word}' is not recognized as a CLI command\r\nmmwDemo:/>"
                os.write(self.master, reply.encode())

    def close(self):
        self._stop.set()
        self._thread.join(2)
        os.close(self.master)
        os.close(self.slave)


@pytest.fixture()
def sdk():
    fake = FakeSdk()
    yield fake
    fake.close()


def test_profile_lines_then_sensor_start_over_a_pseudo_terminal(sdk):
    cli = RadarCli(sdk.device, timeout_s=2.0)
    try:
        sent = cli.configure(PROFILE)
        assert sdk.lines == sent == [c for _, c in profile_commands(PROFILE) if c != "sensorStart"]
        assert "sensorStart" not in sdk.lines
        cli.start()
        cli.stop()
    finally:
        cli.close()
    assert sdk.lines[-2:] == ["sensorStart", "sensorStop"]
    assert sdk.lines[0] == "sensorStop" and any(c.startswith("profileCfg") for c in sdk.lines)


def test_a_refused_profile_line_names_the_file_and_line(sdk, tmp_path):
    bad = tmp_path / "bad.cfg"
    bad.write_text("% comment\nsensorStop\nprofileCfgg 0 77\n")
    cli = RadarCli(sdk.device, timeout_s=2.0)
    try:
        with pytest.raises(InputError, match=r"bad.cfg: line 3: the radar refused 'profileCfgg 0 77'"):
            cli.configure(bad)
    finally:
        cli.close()
