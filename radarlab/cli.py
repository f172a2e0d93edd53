"""The ``radarlab`` command (click). Sub-commands live in :mod:`radarlab.commands` and are
imported only when called, so ``radarlab --help`` stays fast (rerun and dask are heavy)."""

from __future__ import annotations

import importlib
import sys

import click

from radarlab import __version__
from radarlab.errors import MAX_ERROR_CHARS, RadarlabError, error_line, one_line  # noqa: F401 (re-exported)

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


def _error(message: str) -> None:
    click.echo(one_line(f"Error: {message}"), err=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the command line; errors become one line on stderr and exit 1.

    Anything that is not one of radarlab's errors becomes ``Error: FILE: internal error: TYPE:
    message`` (one line); the traceback is printed only with ``RADARLAB_DEBUG=1``. Every error
    line is at most :data:`MAX_ERROR_CHARS` characters.
    """
    import os

    args = list(sys.argv[1:] if argv is None else argv)
    debug = os.environ.get("RADARLAB_DEBUG", "") not in ("", "0")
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
        if isinstance(exc, OSError) and exc.filename is None:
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
