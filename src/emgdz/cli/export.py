"""``emgdz export``: a trained model for deployment outside Python."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from emgdz.cli.common import echo_json, handle_errors


@handle_errors
def export(
    out: Path = typer.Argument(..., help="File to write, e.g. model.onnx."),
    run: Path = typer.Option(..., "--run", help="A run folder written by 'emgdz train'."),
    fmt: str = typer.Option("onnx", "--format", help="Export format: onnx."),
    opset: int = typer.Option(17, "--opset", min=13, help="ONNX opset."),
    json_out: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
):
    """Export the feature extractor, the bounded linear head and the dead-zone (T_dz per
    joint) as one ONNX graph, with the controller's contract in its metadata."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz._core.validation import check_option

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.models import TrainedModel

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.models.onnx_export import check_opset, export_onnx, onnx_metadata

    check_option("--format", fmt, ["onnx"])
    check_opset(opset, "--opset")
    _check_run_and_out(run, out)
    model = TrainedModel.load(run)
    path = export_onnx(model, out, opset=opset)
    if json_out:

        echo_json({"out": str(path), **{k: json.loads(v) if v[:1] in "[{" else v
                                         for k, v in onnx_metadata(model).items()}})
    else:
        typer.echo(f"wrote {path} ({model.config.family}; T_dz "
                   f"{', '.join(f'{t:.3f}' for t in model.t_dz)} N·m)")


def _check_run_and_out(run: Path, out: Path) -> None:
    """As ``predict`` does: the run must be complete (its ``done`` marker) and ``out`` a
    file that is none of the run's files (``RUN/model.onnx`` is fine, ``RUN/model.json``
    or the checkpoint is refused). A folder without ``model.json`` is left to
    :meth:`~emgdz.models.TrainedModel.load`, whose message names what is missing.

    Parameters
    ----------
    run : Path
        The train run's folder.
    out : Path
        The file to write.
    """
    # lazy: the CLI parses its arguments before importing the library
    from emgdz._core.io import check_output, require_complete

    if not (run / "model.json").is_file():
        return              # not a run folder: TrainedModel.load names what is missing
    require_complete(run)
    check_output(out, expect="file", inputs=sorted(run.iterdir()), option="OUT")
