"""``emgdz simulate``: synthetic cohorts in the public layout, and trial plots."""

from __future__ import annotations

import re
import time
from pathlib import Path

import typer

from emgdz.cli.common import echo_json, handle_errors, progress_enabled
from emgdz.cli.config import ConfigFile, Sets

app = typer.Typer(help="Simulate subjects (ABLE arm + 8-muscle human arm) in the public "
                       "dataset layout.", no_args_is_help=True)


def _check_out(out: Path, overwrite: bool) -> None:
    """Refuse a non-empty ``--out`` without ``--overwrite``, and one holding anything but
    subject folders (``S1``, ...) in any case, naming the CLI's options.

    Parameters
    ----------
    out : Path
        The ``--out`` folder.
    overwrite : bool
        ``--overwrite`` was given.

    Raises
    ------
    ValueError
        On a folder that cannot be replaced (the library checks again under its lock).
    """
    if not out.is_dir():
        return
    entries = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    foreign = [n for n in entries if not ((out / n).is_dir() and re.fullmatch(r"S\d+", n))]
    if foreign:
        raise ValueError(f"--out ({out}) holds {foreign[:3]}, which a simulated cohort does "
                         "not (is it a subject or trial folder?); choose another folder")
    if entries and not overwrite:
        raise ValueError(f"--out ({out}) is not empty; pass --overwrite to replace it")


@app.command("cohort")
@handle_errors
def cohort(
    out: Path = typer.Option(..., "--out", help="Folder to write S1/, S2/, ... into."),
    subjects: int = typer.Option(17, "--subjects", min=1, help="Number of subjects."),
    trials: int = typer.Option(10, "--trials", min=0, help="Random-tracking trials each."),
    seed: int = typer.Option(0, "--seed", min=0, help="The same seed gives identical files."),
    tasks: str = typer.Option("", "--tasks", help="Test tasks to add, comma-separated "
                              "(ptt,ltt,rr,pp), or 'all'; a task listed k times gets "
                              "k trials (T0..)."),
    raw: bool = typer.Option(False, "--raw", help="Also write raw 2 kHz EMG (emgRaw.csv)."),
    duration: float = typer.Option(None, "--duration", help="Seconds per random-tracking "
                                   "trial (default: sim.tasks.duration, 30 s as in the "
                                   "paper)."),
    jobs: int = typer.Option(0, "--jobs", min=0, help="Worker processes (0: the usable "
                             "cores: the CPU set, capped by a container's CPU quota)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace a non-empty --out."),
    json_out: bool = typer.Option(False, "--json", help="One JSON document on stdout."),
    config: ConfigFile = None,
    sets: Sets = None,
    body: str = typer.Option(None, "--body", help="The arm the simulated humans drive: "
                             "'emgdz' (default; or sim.body), 'myoarm' or 'myoelbow' "
                             "(MuJoCo / MyoSuite; the 'mujoco' extra)."),
):
    """Simulate a cohort and write it in the public layout (readable by load_quesada).

    The folder appears complete or not at all (written beside it, then renamed); a
    non-empty --out is refused without --overwrite, and a second concurrent writer is
    refused by a lock file. Robot and simulation settings (`emgdz config show simulate`)
    change with --config / --set, e.g. --set robot.upper_mass=2.5
    --set sim.human.model_error=0.1.
    """
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.cli.config import resolve

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.sim.cohort import simulate_cohort

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.sim.tasks import TEST_TASKS

    sections = resolve("simulate", config, sets)
    sim = sections["sim"]
    if body is not None:
        # lazy: the CLI parses its arguments before importing the library
        from dataclasses import replace

        sim = replace(sim, body=body)
    if sim.body != "emgdz":
        # lazy: the CLI parses its arguments before importing the library
        from emgdz.sim.mujoco_model import check_body, require_mujoco

        # one line naming the extra
        require_mujoco(check_body(sim.body, "--body" if body else "sim.body"))
    _check_out(out, overwrite)
    task_list = list(TEST_TASKS) if tasks == "all" else [t for t in tasks.split(",") if t]
    bar = None
    if progress_enabled(json_out):
        from tqdm import tqdm  # lazy: tqdm (importing this module does not load it)

        bar = tqdm(total=subjects, desc="subjects", unit="subj")
    t0 = time.perf_counter()
    simulate_cohort(subjects, trials, seed=seed, tasks=task_list, raw=raw,
                    jobs=jobs or None, out=out, duration=duration, overwrite=overwrite,
                    settings=sim, able=sections["robot"],
                    progress=(lambda _: bar.update(1)) if bar else None)
    if bar:
        bar.close()
    elapsed = time.perf_counter() - t0
    info = {"out": str(out), "subjects": subjects, "trials": trials, "tasks": task_list,
            "seed": seed, "body": sim.body, "seconds": round(elapsed, 2)}
    if json_out:
        echo_json(info)
    else:
        typer.echo(f"wrote {subjects} subject(s) x {trials} trial(s)"
                   f"{' + ' + ','.join(task_list) if task_list else ''} to {out} "
                   f"in {elapsed:.1f} s")


@app.command("plot")
@handle_errors
def plot(
    root: Path = typer.Argument(..., help="Dataset folder (public layout)."),
    subject: str = typer.Option("S1", "--subject", help="Subject id."),
    trial: str = typer.Option("T0", "--trial", help="Trial folder, e.g. T0."),
    protocol: str = typer.Option("MJ", "--protocol", help="Protocol folder of the trial."),
    out: Path = typer.Option(None, "--out", help="Image file, .png (300 dpi), .pdf or .svg "
                             "(default: SUBJECT_PROTOCOL_TRIAL.png, e.g. S1_MJ_T0.png)."),
):
    """Draw one trial: joint angles, torques and the 8 EMG envelopes (shoulder and elbow
    muscles in separate panels)."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz._core.io import atomic_write_bytes, check_output

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.data import load_quesada

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.plots.style import render

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.plots.trial import plot_trial

    out = out or Path(f"{subject}_{protocol}_{trial}.png")
    check_output(out, expect="file", inputs=[root])
    fmt = out.suffix.lstrip(".").lower()
    if fmt not in ("png", "pdf", "svg"):
        raise ValueError(f"--out {out}: the image must be .png, .pdf or .svg")
    ds = load_quesada(root, subjects=[subject], protocol=protocol, raw=False, mvc=False)
    fig = plot_trial(ds.subject(subject).trial(trial))
    atomic_write_bytes(out, render(fig, fmt))
    typer.echo(f"wrote {out}")
