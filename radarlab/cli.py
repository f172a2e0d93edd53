"""The ``radarlab`` command (click). Sub-commands live in :mod:`radarlab.commands` and are
imported only when called, so ``radarlab --help`` stays fast (rerun and dask are heavy)."""

from __future__ import annotations

import importlib
import sys

import click

from radarlab import __version__
from radarlab.errors import RadarlabError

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


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the command line; errors become one line on stderr and exit 1."""
    try:
        cli.main(args=argv, prog_name="radarlab", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.Abort:
        click.echo("Aborted.", err=True)
        return 130
    except (RadarlabError, OSError) as exc:
        click.echo(f"Error: {exc}", err=True)
        return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
