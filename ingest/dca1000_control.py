"""The DCA1000's configuration port (UDP 4096): the command packets that configure the FPGA
and start and stop recording.

Packet (little-endian, as in TI's DCA1000EVM CLI ``rf_api.h`` and the card's user guide)::

    uint16 header 0xA55A | uint16 command | uint16 data size | data | uint16 footer 0xEEAA

Reply: ``header | command | uint16 status (0 = success) | footer`` (8 bytes). Commands used:
SYSTEM_CONNECT (0x09, no data), READ_FPGA_VERSION (0x0E; the status carries the version),
CONFIG_FPGA_GEN (0x03; 6 bytes: logging mode 1 = raw / 2 = multi, LVDS lanes 1 = 4 / 2 = 2,
transfer mode 1 = LVDS capture / 2 = playback, capture mode 2 = Ethernet stream / 1 = SD card,
data format 1..3 = 12/14/16 bit, timer 30 s), CONFIG_PACKET_DATA (0x0B; 6 bytes: packet size
bytes, packet delay in 8 ns ticks, 0), RECORD_START (0x05), RECORD_STOP (0x06).

:class:`DcaControl` sends them and checks the replies; :class:`FakeDca` answers like the card
(on 127.0.0.1, for tests and demos) and records what it was sent.
"""

from __future__ import annotations

import socket
import struct
import threading
from dataclasses import dataclass, field

from radarlab.errors import InputError

__all__ = [
    "COMMANDS",
    "CONFIG_PORT",
    "DcaControl",
    "FakeDca",
    "FpgaConfig",
    "command_packet",
    "parse_command",
    "parse_reply",
    "reply_packet",
]

CONFIG_PORT = 4096
HEADER = 0xA55A
FOOTER = 0xEEAA
COMMANDS = {
    "RESET_FPGA": 0x01,
    "RESET_AR_DEV": 0x02,
    "CONFIG_FPGA_GEN": 0x03,
    "CONFIG_EEPROM": 0x04,
    "RECORD_START": 0x05,
    "RECORD_STOP": 0x06,
    "PLAYBACK_START": 0x07,
    "PLAYBACK_STOP": 0x08,
    "SYSTEM_CONNECT": 0x09,
    "SYSTEM_ERROR": 0x0A,
    "CONFIG_PACKET_DATA": 0x0B,
    "CONFIG_DATA_MODE_AR_DEV": 0x0C,
    "INIT_FPGA_PLAYBACK": 0x0D,
    "READ_FPGA_VERSION": 0x0E,
}
_NAMES = {v: k for k, v in COMMANDS.items()}


def command_packet(command: int, data: bytes = b"") -> bytes:
    """One configuration-port packet."""
    return struct.pack("<HHH", HEADER, command, len(data)) + data + struct.pack("<H", FOOTER)


def parse_command(packet: bytes) -> tuple[int, bytes]:
    """(command, data) of a packet; ValueError if it is not a well-formed command."""
    if len(packet) < 8:
        raise ValueError(f"a command packet has at least 8 bytes, got {len(packet)}")
    header, command, size = struct.unpack_from("<HHH", packet, 0)
    if header != HEADER or len(packet) != 8 + size or struct.unpack_from("<H", packet, 6 + size)[0] != FOOTER:
        raise ValueError(f"malformed command packet {packet.hex()}")
    return command, bytes(packet[6 : 6 + size])


def reply_packet(command: int, status: int = 0) -> bytes:
    """The card's reply to ``command``."""
    return struct.pack("<HHHH", HEADER, command, status & 0xFFFF, FOOTER)


def parse_reply(packet: bytes) -> tuple[int, int]:
    """(command, status) of a reply; ValueError if malformed."""
    if len(packet) != 8:
        raise ValueError(f"a reply has 8 bytes, got {len(packet)}")
    header, command, status, footer = struct.unpack("<HHHH", packet)
    if header != HEADER or footer != FOOTER:
        raise ValueError(f"malformed reply {packet.hex()}")
    return command, status


@dataclass(frozen=True)
class FpgaConfig:
    """CONFIG_FPGA_GEN and CONFIG_PACKET_DATA settings (defaults: raw logging, 4 LVDS lanes,
    LVDS capture streamed over Ethernet, 16-bit samples; 1472-byte packets 25 us apart)."""

    logging_mode: int = 1
    lvds_mode: int = 1
    transfer_mode: int = 1
    capture_mode: int = 2
    data_format: int = 3
    timer_s: int = 30
    packet_bytes: int = 1472
    packet_delay_us: float = 25.0

    def fpga_data(self) -> bytes:
        """The 6 data bytes of CONFIG_FPGA_GEN."""
        return bytes(
            [
                self.logging_mode,
                self.lvds_mode,
                self.transfer_mode,
                self.capture_mode,
                self.data_format,
                self.timer_s,
            ]
        )

    def packet_data(self) -> bytes:
        """The 6 data bytes of CONFIG_PACKET_DATA (delay in 8 ns ticks)."""
        ticks = int(round(self.packet_delay_us * 1000 / 8))
        return struct.pack("<HHH", self.packet_bytes, ticks, 0)


class DcaControl:
    """Commands to a DCA1000 at ``address`` (its configuration port), from ``bind`` (the host's
    address on the card's network; 127.0.0.1 for the fake). Every reply is awaited at most
    ``timeout_s``; an error reply or silence is an :class:`InputError` naming the command."""

    def __init__(
        self, address: tuple[str, int], *, bind: tuple[str, int] = ("127.0.0.1", 0), timeout_s: float = 1.0
    ):
        self.address = address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(bind)
        self.sock.settimeout(timeout_s)
        self.timeout_s = timeout_s

    def send(self, name: str, data: bytes = b"") -> int:
        """Send command ``name`` and return the status of the reply (0 = success; for
        READ_FPGA_VERSION the version)."""
        code = COMMANDS[name]
        self.sock.sendto(command_packet(code, data), self.address)
        try:
            reply, _ = self.sock.recvfrom(64)
        except TimeoutError:
            raise InputError(
                f"the DCA1000 at {self.address[0]}:{self.address[1]} did not answer {name} within "
                f"{self.timeout_s:g} s",
                fix="check the cable, the card's power and that the host is on 192.168.33.30",
            ) from None
        got, status = parse_reply(reply)
        if got != code:
            raise InputError(f"the DCA1000 answered {_NAMES.get(got, hex(got))} to {name}")
        if status != 0 and name != "READ_FPGA_VERSION":
            raise InputError(f"the DCA1000 refused {name} (status {status})", fix="power-cycle the card")
        return status

    def configure(self, cfg: FpgaConfig | None = None) -> int:
        """SYSTEM_CONNECT, READ_FPGA_VERSION, CONFIG_FPGA_GEN, CONFIG_PACKET_DATA; returns the
        FPGA version word."""
        cfg = cfg or FpgaConfig()
        self.send("SYSTEM_CONNECT")
        version = self.send("READ_FPGA_VERSION")
        self.send("CONFIG_FPGA_GEN", cfg.fpga_data())
        self.send("CONFIG_PACKET_DATA", cfg.packet_data())
        return version

    def start_record(self) -> None:
        """RECORD_START: the card streams ADC data to the data port."""
        self.send("RECORD_START")

    def stop_record(self) -> None:
        """RECORD_STOP."""
        self.send("RECORD_STOP")

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


@dataclass
class FakeDca:
    """A configuration port answering like the card on 127.0.0.1 (a thread; every wait
    bounded). ``received`` lists (command name, data); ``fail`` maps a command name to the
    status it answers instead of 0; ``silent`` names commands it never answers."""

    version: int = 0x0102
    fail: dict[str, int] = field(default_factory=dict)
    silent: set[str] = field(default_factory=set)
    received: list[tuple[str, bytes]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.address = self.sock.getsockname()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="radarlab-fake-dca", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                packet, peer = self.sock.recvfrom(2048)
            except TimeoutError:
                continue
            except OSError:
                return
            try:
                code, data = parse_command(packet)
            except ValueError:
                continue
            name = _NAMES.get(code, hex(code))
            self.received.append((name, data))
            if name in self.silent:
                continue
            status = self.version if name == "READ_FPGA_VERSION" else self.fail.get(name, 0)
            self.sock.sendto(reply_packet(code, status), peer)

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def __enter__(self) -> FakeDca:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
