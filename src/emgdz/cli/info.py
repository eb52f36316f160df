"""``emgdz info``: versions, torch threads, device."""

from __future__ import annotations

import typer

from emgdz.cli.common import echo_json


def info(json_out: bool = typer.Option(False, "--json", help="One JSON document on stdout.")):
    """Show versions, torch threads and the compute device."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.runs import environment

    env = environment()
    if json_out:
        echo_json(env)
        return
    typer.echo(f"emgdz {env['versions']['emgdz']}  (python {env['python']})")
    for k, v in env["versions"].items():
        if k != "emgdz":
            typer.echo(f"  {k:<20} {v}")
    typer.echo(f"  device               {env['device']}")
    typer.echo(f"  torch threads        {env['torch_threads']}  (cpu count {env['cpu_count']})")
    typer.echo(f"  git commit           {env['git_commit']}")
