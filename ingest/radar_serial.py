"""The radar's CLI over its serial port (mmWave SDK demo): the ``.cfg`` lines, then
``sensorStart``.

Each non-comment line of the profile (``%`` starts a comment) is written with a newline and
the reply read up to the prompt (``mmwDemo:/>``); the SDK answers ``Done`` on success and a
line with ``Error`` (or ``not recognized``) on failure, which becomes an :class:`InputError`
naming the file and line. ``sensorStart`` in the profile is held back and sent by
:meth:`RadarCli.start` once the capture side is ready; :meth:`RadarCli.stop` sends
``sensorStop``. Every read is bounded by ``timeout_s``.

The port is opened with pyserial (``serial_for_url``, so ``loop://`` and pseudo-terminals
work as well as ``/dev/ttyACM0``); the tests talk to a fake SDK on an ``os.openpty`` pair.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from radarlab.errors import InputError

__all__ = ["PROMPT", "RadarCli", "profile_commands"]

PROMPT = b"mmwDemo:/>"


def profile_commands(path: str | Path) -> list[tuple[int, str]]:
    """(line number, command) of an SDK ``.cfg``, comments and blank lines left out."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as err:
        raise InputError(f"cannot read the profile ({err.strerror})", path=p) from None
    out = []
    for i, line in enumerate(text.splitlines(), start=1):
        cmd = line.split("%", 1)[0].strip()
        if cmd:
            out.append((i, cmd))
    if not out:
        raise InputError("the profile holds no CLI commands", path=p, fix="pass an mmWave SDK .cfg")
    return out


class RadarCli:
    """The SDK CLI on ``port`` (a device path or pyserial URL) at ``baud_rate`` (115200 for
    the xWR CLI port)."""

    def __init__(self, port: str, *, baud_rate: int = 115200, timeout_s: float = 2.0, serial: Any = None):
        if serial is None:
            try:
                import serial as pyserial
            except ImportError:
                raise InputError(
                    "controlling the radar needs pyserial", fix="pip install pyserial (radarlab[live])"
                ) from None
            try:
                serial = pyserial.serial_for_url(port, baudrate=baud_rate, timeout=0.05)
            except (pyserial.SerialException, ValueError) as err:
                raise InputError(f"cannot open the radar's serial port {port} ({err})") from None
        self.serial = serial
        self.port = port
        self.timeout_s = timeout_s
        self.start_line: tuple[Path, int] | None = None

    def command(self, text: str, *, where: str = "") -> str:
        """Send one command line and return the reply (up to the prompt)."""
        self.serial.write(text.encode("ascii") + b"\n")
        self.serial.flush()
        deadline = time.monotonic() + self.timeout_s
        buf = b""
        while PROMPT not in buf:
            if time.monotonic() > deadline:
                raise InputError(
                    f"{where}the radar did not answer {text!r} within {self.timeout_s:g} s "
                    f"(got {buf.decode('ascii', 'replace').strip()!r})",
                    fix="check the CLI port (not the data port) and the baud rate",
                )
            buf += self.serial.read(256)
        reply = buf.split(PROMPT, 1)[0].decode("ascii", "replace")
        if "error" in reply.lower() or "not recognized" in reply.lower():
            last = [ln.strip() for ln in reply.splitlines() if ln.strip()]
            raise InputError(f"{where}the radar refused {text!r}: {last[-1] if last else reply!r}")
        return reply

    def configure(self, profile: str | Path, *, skip: Sequence[str] = ("sensorStart",)) -> list[str]:
        """Send the profile's commands (``sensorStart`` held back); returns the commands sent."""
        p = Path(profile)
        sent = []
        for line_no, cmd in profile_commands(p):
            if cmd.split()[0] in skip:
                self.start_line = (p, line_no)
                continue
            self.command(cmd, where=f"{p}: line {line_no}: ")
            sent.append(cmd)
        return sent

    def start(self) -> None:
        """``sensorStart``: the radar begins to chirp."""
        self.command("sensorStart")

    def stop(self) -> None:
        """``sensorStop``."""
        self.command("sensorStop")

    def close(self) -> None:
        """Close the port."""
        self.serial.close()
