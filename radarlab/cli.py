"""The ``radarlab`` command (click). Sub-commands live in :mod:`radarlab.commands` and are
imported only when called, so ``radarlab --help`` stays fast (rerun and dask are heavy)."""

from __future__ import annotations

import importlib
import sys
from typing import Any

import click

from radarlab import __version__
from radarlab.errors import MAX_ERROR_CHARS, RadarlabError, cut_line, error_line, one_line  # noqa: F401 (re-exported)

#: command name -> "module:attribute" of its click command
COMMANDS: dict[str, str] = {
    "info": "radarlab.commands.ingest_cmd:info",
    "ingest": "radarlab.commands.ingest_cmd:ingest",
    "process": "radarlab.commands.process_cmd:process",
    "simulate": "radarlab.commands.simulate_cmd:simulate",
    "compare": "radarlab.commands.compare_cmd:compare",
    "highway": "radarlab.commands.highway_cmd:highway",
    "highway-misses": "radarlab.commands.highway_cmd:highway_misses",
    "view": "radarlab.commands.view_cmd:view",
    "reproduce": "radarlab.commands.compare_cmd:reproduce",
    "init": "radarlab.commands.init_cmd:init",
    "validate": "radarlab.commands.init_cmd:validate",
    "live": "radarlab.commands.live_cmd:live",
    "replay": "radarlab.commands.live_cmd:replay",
    "steps": "radarlab.commands.live_cmd:steps",
}

_HELP = {
    "info": "Format, waveform, shape, duration, lost packets, activation plan of a file or session.",
    "ingest": "Any raw file or session -> netCDF.",
    "process": "Processing chain: maps, noise floor per frame, detections.",
    "simulate": "The simulated twin of a session, or a preset layout.",
    "compare": "Measurement vs simulation: curves, agreement, report.",
    "highway": "Highway study: PD vs penetration for every mitigation (dask).",
    "highway-misses": "Which interferer masked the target in each missed dwell of one configuration.",
    "view": "Signal maps and detections in the rerun viewer.",
    "reproduce": "The paper's experimental claims, paper value vs radarlab value.",
    "init": "A commented session.toml skeleton from a capture and its configuration.",
    "validate": "Every problem of a session at once: manifest, files, recording vs manifest.",
    "live": "Live chamber monitor: DCA1000 stream -> chain, rerun viewer, session folder.",
    "replay": "Play a capture as DCA1000 packets on loopback (real rate, optional losses).",
    "steps": "Activation steps proposed from a recording's noise floor.",
}


class LazyGroup(click.Group):
    """A group whose commands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(super().list_commands(ctx)) | set(COMMANDS))

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in self.commands:
            return self.commands[cmd_name]
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        module_name, attr = target.split(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as err:
            if err.name and err.name.startswith("radarlab.commands"):
                return None
            raise
        command = getattr(module, attr, None)
        if command is None:
            return None
        self.commands[cmd_name] = command
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, _HELP.get(name, "")) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="radarlab")
def cli() -> None:
    """radarlab: automotive-radar interference experiments.

    Ingest raw ADC captures and detection logs, run the processing chain, simulate the
    interference experiment at IF level, and compare measurement with simulation.
    """


def _argument_path(argv: list[str]) -> str:
    """The first argument that names an existing file or folder (for the last-resort error)."""
    import os

    for arg in argv:
        if not arg.startswith("-") and arg not in COMMANDS and os.path.lexists(arg):
            return arg
    return "radarlab"


#: the options that name a command's output
_OUTPUT_OPTIONS = ("-o", "--output", "--rrd")


def _output_argument(argv: list[str]) -> str | None:
    """The output named on the command line (``-o OUT``, ``--output=OUT``, ``--rrd OUT``)."""
    for i, arg in enumerate(argv):
        if arg in _OUTPUT_OPTIONS and i + 1 < len(argv):
            return argv[i + 1]
        for opt in _OUTPUT_OPTIONS[1:]:
            if arg.startswith(opt + "="):
                return arg.split("=", 1)[1]
        if arg.startswith("-o") and len(arg) > 2 and not arg.startswith("--"):
            return arg[2:]
    return None


def _disk_full(exc: BaseException, argv: list[str]) -> Exception | None:
    """For an ``OSError`` of a full disk, quota or file-size limit raised by any command: the
    one-line error naming the command's output (else the file of the error), saying what to
    do; ``None`` for any other error."""
    import errno

    if not isinstance(exc, OSError) or exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return None
    from radarlab.io import disk_full_error

    target = _output_argument(argv) or exc.filename or _argument_path(argv)
    return disk_full_error(exc, target)


def _error(message: str) -> None:
    click.echo(one_line(f"Error: {message}"), err=True)


class CappedLines:
    """A text stream that passes everything to ``stream`` but cuts each complete line written
    through it to :data:`MAX_ERROR_CHARS` characters: the sink behind every warning and error
    line a command prints, so none floods the terminal whatever it quotes. ``prefixes``
    (lower case) limits the cut to lines that start with one of them (stdout: only warning
    lines). Progress lines redrawn with carriage returns are left alone, and so is a write
    that continues a line begun by an earlier one."""

    def __init__(self, stream: Any, prefixes: tuple[str, ...] | None = None) -> None:
        self._stream = stream
        self._prefixes = prefixes
        self._at_line_start = True

    def write(self, text: Any) -> int:
        if not isinstance(text, str):
            return self._stream.write(text)  # bytes: the wrapped stream's own answer
        pieces = text.split("\n")
        out = []
        for i, piece in enumerate(pieces):
            starts_line = self._at_line_start if i == 0 else True
            if (
                starts_line
                and len(piece) > MAX_ERROR_CHARS
                and "\r" not in piece
                and (self._prefixes is None or piece.lstrip().lower().startswith(self._prefixes))
            ):
                piece = cut_line(piece)
            out.append(piece)
        if pieces[-1] or len(pieces) > 1:
            self._at_line_start = pieces[-1] == ""
        self._stream.write("\n".join(out))
        return len(text)

    def __getattr__(self, name: str) -> Any:  # encoding, errors, buffer, flush, isatty, fileno ...
        return getattr(self._stream, name)


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: Any = None,
    line: str | None = None,
) -> None:
    """``warnings.showwarning`` while a command runs: a Python warning (radarlab's own or a
    library's) becomes one ``Warning: ...`` line of at most :data:`MAX_ERROR_CHARS` characters
    on stderr, without the source line Python would quote under it. Categories other than
    ``UserWarning`` and its subclasses are named."""
    label = "" if issubclass(category, UserWarning) else f"{category.__name__}: "
    stream = file if file is not None else sys.stderr
    try:
        stream.write(one_line(f"Warning: {label}{message}") + "\n")
    except (OSError, ValueError):  # a closed or broken stderr: the warning is lost, not the run
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the command line; errors become one line on stderr and exit 1.

    Anything that is not one of radarlab's errors becomes ``Error: FILE: internal error: TYPE:
    message`` (one line); the traceback is printed only with ``RADARLAB_DEBUG=1``. Every error
    and warning line is at most :data:`MAX_ERROR_CHARS` characters: stderr (and the warning
    lines of stdout) pass through :class:`CappedLines` while the command runs, and Python
    warnings are shown as one line each (:func:`_show_warning`). With ``RADARLAB_DEBUG=1``
    stderr is left uncut, so a traceback stays whole.
    """
    import os
    import warnings

    args = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("RADARLAB_DEBUG", "") not in ("", "0")
    saved = sys.stdout, sys.stderr, warnings.showwarning
    if not debug:
        sys.stderr = CappedLines(sys.stderr)
    sys.stdout = CappedLines(sys.stdout, prefixes=("warning", "error"))
    warnings.showwarning = _show_warning
    try:
        return _run(args, debug)
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        sys.stdout, sys.stderr, warnings.showwarning = saved


def _run(args: list[str], debug: bool) -> int:
    """:func:`main` without the stream set-up: run the command, map its errors to one line."""
    try:
        cli.main(args=args, prog_name="radarlab", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.ClickException as exc:
        message = exc.format_message()
        if isinstance(exc, click.UsageError) and exc.ctx is not None:
            message += f" (see {exc.ctx.command_path} --help)"
        _error(message)
        return exc.exit_code
    except click.Abort:
        click.echo("Aborted.", err=True)
        return 130
    except KeyboardInterrupt:
        click.echo("Aborted.", err=True)
        return 130
    except BrokenPipeError:
        return 1
    except (RadarlabError, OSError) as exc:
        if debug:
            import traceback

            traceback.print_exc()
        full = _disk_full(exc, args)
        if full is not None:  # name the output the user gave, not a temporary file inside it
            click.echo(error_line(full), err=True)
        elif isinstance(exc, OSError) and exc.filename is None:
            _error(f"{_argument_path(args)}: {exc.strerror or exc}")
        elif isinstance(exc, RadarlabError):
            click.echo(error_line(exc), err=True)
        else:
            _error(str(exc))
        return 1
    except RuntimeError as exc:
        if debug:
            import traceback

            traceback.print_exc()
        text = str(exc)
        if text.startswith("Symlink loop from"):  # pathlib.Path.resolve on a loop (Python < 3.13)
            target = text.split("from", 1)[1].strip().strip("'")
            _error(f"{target}: symlink loop (the link points back at itself)")
        else:
            _error(f"{_argument_path(args)}: internal error: {type(exc).__name__}: {text or repr(exc)}")
        return 1
    except MemoryError as exc:
        if debug:
            import traceback

            traceback.print_exc()
        _error(
            f"{_argument_path(args)}: out of memory ({exc or 'MemoryError'}): the input claims "
            "more than this machine holds"
        )
        return 1
    except (Exception, RecursionError) as exc:  # last resort: one line, never a traceback
        if debug:
            import traceback

            traceback.print_exc()
        text = str(exc) or repr(exc)
        _error(f"{_argument_path(args)}: internal error: {type(exc).__name__}: {text}")
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
