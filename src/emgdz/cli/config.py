"""``--config FILE.yaml`` / ``--set key.sub=value`` of ``train``, ``evaluate`` and
``simulate``, and ``emgdz config show``: the effective configuration of a command."""

from __future__ import annotations

import difflib
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer
import yaml

from emgdz.cli.common import handle_errors

ConfigFile = Annotated[Path | None, typer.Option(
    "--config", metavar="FILE.yaml",
    help="YAML overrides, a mapping of sections shaped like the output of `emgdz config "
         "show COMMAND`.")]
Sets = Annotated[list[str] | None, typer.Option(
    "--set", metavar="KEY.SUB=VALUE",
    help="Override one key (value read as YAML), e.g. model.hidden=64 (train), "
         "models.4hnn.hidden=64 (evaluate), robot.upper_mass=2.5 (simulate); repeatable, "
         "applied after --config.")]

COMMANDS = ("train", "evaluate", "simulate")

app = typer.Typer(help="The effective configuration of a command (defaults + overrides).",
                  no_args_is_help=True)


def default_sections(command: str, model: str = "4hnn") -> dict:
    """The configurable sections of ``command`` with their packaged defaults."""
    if command == "train":
        # lazy: the CLI parses its arguments before importing the library
        from emgdz.models.config import model_config

        return {"model": model_config(model)}
    if command == "evaluate":
        # lazy: the CLI parses its arguments before importing the library
        from emgdz.evaluate import EvalConfig

        # lazy: the CLI parses its arguments before importing the library
        from emgdz.models.config import MODEL_NAMES, model_config

        # lazy: the CLI parses its arguments before importing the library
        from emgdz.sim.human import HumanParams

        return {"evaluate": EvalConfig(), "models": {m: model_config(m) for m in MODEL_NAMES},
                "human": HumanParams()}
    if command == "simulate":
        # lazy: the CLI parses its arguments before importing the library
        from emgdz.sim.subject import SimSettings, load_able_config

        return {"robot": load_able_config(), "sim": SimSettings()}
    raise ValueError(f"command {command!r} has no configuration; use one of {list(COMMANDS)}")


def resolve(command: str, config: Path | None, sets: list[str] | None,
            model: str = "4hnn") -> dict:
    """The sections of ``command`` after ``--config`` then each ``--set``."""
    from emgdz import overrides  # lazy: the CLI parses its arguments before importing the library

    return overrides.resolve(default_sections(command, model), config=config,
                             sets=sets or (), command=f"emgdz {command}")


def changed(new, old) -> dict:
    """The keys of dataclass ``new`` that differ from ``old`` (for sweep contexts)."""
    a, b = asdict(new), asdict(old)
    return {k: v for k, v in a.items() if b.get(k) != v}


@app.command("show")
@handle_errors
def show(
    command: str = typer.Argument("train", metavar="COMMAND",
                                  help="train, evaluate or simulate."),
    model: str = typer.Option("4hnn", "--model", help="Model family (train)."),
    config: ConfigFile = None,
    sets: Sets = None,
):
    """Print the effective configuration (YAML) a command would run with."""
    from emgdz import overrides  # lazy: the CLI parses its arguments before importing the library

    if command not in COMMANDS:

        close = difflib.get_close_matches(command, COMMANDS, n=1)
        raise ValueError(f"unknown command {command!r}: valid are {list(COMMANDS)}"
                         + (f"; did you mean {close[0]!r}?" if close else ""))
    sections = resolve(command, config, sets, model)
    doc = overrides.as_dict(sections)
    if command == "evaluate":           # derived from `models` and `human` when it runs
        for derived in ("model_overrides", "human"):
            doc["evaluate"].pop(derived, None)
    typer.echo(f"# effective configuration of `emgdz {command}`", nl=True)
    typer.echo(yaml.safe_dump(doc, sort_keys=False).rstrip())
