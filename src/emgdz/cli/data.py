"""``emgdz data check PATH``: read a dataset (any supported format) and summarise it;
``emgdz data convert SRC --to quesada|bids OUT``: write it in the public layout or BIDS."""

from __future__ import annotations

from pathlib import Path

import typer

from emgdz.cli.common import FORMAT_HELP, check_given_paths, echo_json, handle_errors

app = typer.Typer(help="Inspect and convert datasets (public layout, BIDS, EDF, C3D, OpenSim, "
                       ".mat).",
                  no_args_is_help=True)


@app.command("check")
@handle_errors
def check(
    root: Path = typer.Argument(..., help="Dataset folder (or one recording file)."),
    protocol: str = typer.Option("MJ", help="Protocol folder(s), comma-separated, or 'all' "
                                            "(public layout)."),
    fmt: str = typer.Option("auto", "--format", help=FORMAT_HELP),
    mapping: Path = typer.Option(None, "--mapping", help="Mapping file (YAML): channels, "
                                                          "units, rates, file names."),
    json_out: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
):
    """Read every trial and print subjects, trials, durations, rates and value ranges."""
    check_given_paths((root, "does not exist"), (mapping, "mapping file does not exist"))
    from emgdz.data import load  # lazy: the CLI parses its arguments before importing the library

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.data.summary import summarise

    proto = protocol if protocol == "all" else [p for p in protocol.split(",") if p]
    ds = load(root, format=fmt, mapping=mapping,
              protocol=proto if len(proto) != 1 else proto[0])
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


@app.command("convert")
@handle_errors
def convert(
    src: Path = typer.Argument(..., help="Dataset folder (or one recording file)."),
    out: Path = typer.Argument(..., help="Output folder (must not exist or be empty)."),
    to: str = typer.Option(..., "--to", help="quesada (the public layout) or bids."),
    fmt: str = typer.Option("auto", "--format", help="Format of SRC: " + FORMAT_HELP),
    mapping: Path = typer.Option(None, "--mapping", help="Mapping file (YAML)."),
    protocol: str = typer.Option("all", help="Protocol folder(s) of a public-layout SRC."),
):
    """Convert recordings to the public layout or to BIDS (EMG + motion)."""
    check_given_paths((src, "does not exist"), (mapping, "mapping file does not exist"))
    # lazy: the CLI parses its arguments before importing the library
    from emgdz._core.io import check_output

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.data import convert as convert_data

    check_output(out, expect="dir", inputs=[src, mapping])  # never inside or onto an input
    path = convert_data(src, to, out, format=fmt, mapping=mapping, protocol=protocol)
    typer.echo(f"wrote {to} dataset to {path}")
