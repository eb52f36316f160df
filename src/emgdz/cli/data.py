"""``emgdz data check DIR``: read a dataset in the public layout and summarise it."""

from __future__ import annotations

from pathlib import Path

import typer

from emgdz.cli.common import echo_json, handle_errors

app = typer.Typer(help="Inspect datasets in the public (Quesada et al.) layout.",
                  no_args_is_help=True)


@app.command("check")
@handle_errors
def check(
    root: Path = typer.Argument(..., help="Dataset folder holding S1/, S2/, ..."),
    protocol: str = typer.Option("MJ", help="Protocol folder(s), comma-separated, or 'all'."),
    json_out: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
):
    """Read every trial and print subjects, trials, durations, rates and value ranges."""
    from emgdz.data import load_quesada
    from emgdz.data.summary import summarise

    proto = protocol if protocol == "all" else [p for p in protocol.split(",") if p]
    ds = load_quesada(root, protocol=proto if len(proto) != 1 else proto[0])
    summary = summarise(ds)
    if json_out:
        echo_json(summary)
        return
    typer.echo(f"dataset {root}: {summary['n_subjects']} subject(s), {summary['n_trials']} "
               f"trial(s), {summary['total_duration_s']:.1f} s in all")
    typer.echo(f"  sampling rate {summary['fs']} Hz; raw EMG rate {summary['fs_raw'] or '-'}")
    typer.echo(f"  {'subject':<8} {'trials':>6} {'duration (s)':>13}  tasks")
    for s in summary["subjects"]:
        typer.echo(f"  {s['id']:<8} {s['n_trials']:>6} {s['duration_s']:>13.1f}  "
                   f"{','.join(s['tasks'])}")
    typer.echo(f"  {'channel':<16} {'min':>9} {'p50':>9} {'p99':>9} {'max':>9}")
    for group, unit in (("torque", "N·m"), ("angle", "rad"), ("emg", "MVC")):
        for name, r in summary[group].items():
            typer.echo(f"  {group + ':' + name:<16} {r['min']:>9.3f} {r['p50']:>9.3f} "
                       f"{r['p99']:>9.3f} {r['max']:>9.3f}  {unit}")
