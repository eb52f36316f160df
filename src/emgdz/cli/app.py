"""The ``emgdz`` Typer application."""

from __future__ import annotations

import typer

from emgdz import __version__
from emgdz.cli import config as config_cmd
from emgdz.cli import data as data_cmd
from emgdz.cli import evaluate as evaluate_cmd
from emgdz.cli import simulate as simulate_cmd
from emgdz.cli.common import STATE, setup_logging
from emgdz.cli.export import export
from emgdz.cli.info import info
from emgdz.cli.live import run as run_live
from emgdz.cli.live import stream as stream_cmd
from emgdz.cli.train import predict, train

app = typer.Typer(
    name="emgdz",
    help="EMG-driven exoskeleton assistance with a provable matched-assistance guarantee.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"emgdz {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    verbose: int = typer.Option(0, "-v", "--verbose", count=True, help="More log output."),
    quiet: bool = typer.Option(False, "-q", "--quiet", help="Warnings and errors only."),
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
):
    setup_logging(-1 if quiet else verbose)
    STATE["quiet"] = quiet


app.command("info")(info)
app.command("train")(train)
app.command("predict")(predict)
app.command("export")(export)
app.command("run")(run_live)
simulate_cmd.app.command("stream")(stream_cmd)
app.add_typer(data_cmd.app, name="data")
app.add_typer(simulate_cmd.app, name="simulate")
app.add_typer(evaluate_cmd.app, name="evaluate")
app.add_typer(config_cmd.app, name="config")


def main() -> None:  # console-script entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
