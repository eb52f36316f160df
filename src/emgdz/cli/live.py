"""``emgdz run`` (live assistance over LSL) and ``emgdz simulate stream``."""

from __future__ import annotations

from pathlib import Path

import typer

from emgdz.cli.common import echo_json, handle_errors


def _floats(text: str | None, name: str):
    if not text:
        return None
    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{name} ({text!r}) must be comma-separated numbers") from None


@handle_errors
def run(
    model: Path = typer.Option(..., "--model", help="A run folder written by 'emgdz train'."),
    lsl_in: str = typer.Option(..., "--lsl-in", help="Name of the LSL EMG stream (raw EMG "
                               "at its declared rate, or envelopes of type EMGEnvelope)."),
    lsl_out: str = typer.Option(None, "--lsl-out", help="Name of the output stream "
                                "(default: <lsl-in>-emgdz)."),
    duration: float = typer.Option(None, "--duration", min=0.0, help="Seconds of stream "
                                   "time to run (default: until the stream ends)."),
    mvc: str = typer.Option(None, "--mvc", help="MVC per muscle, comma-separated in the "
                            "model's muscle order (default: the stream's <mvc> values)."),
    kind: str = typer.Option("auto", "--input", help="auto, raw or envelope."),
    resolve_timeout: float = typer.Option(10.0, "--timeout", min=0.1,
                                          help="Seconds to wait for the input stream."),
    json_out: bool = typer.Option(False, "--json", help="One JSON summary on stdout."),
):
    """Run the real-time pipeline (causal envelopes, model, dead-zone T_dz = 2 L_B*,
    watchdog) on an LSL EMG stream; publish τ̂_h, τ_r and the watchdog state on an LSL
    outlet, stamped with the instant they refer to. Extra: live (pylsl)."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.live.lsl import run_lsl

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.models import TrainedModel

    m = TrainedModel.load(model)
    mv = _floats(mvc, "--mvc")
    if mv is not None and len(mv) != len(m.muscles):
        raise ValueError(f"--mvc has {len(mv)} values; the model has {len(m.muscles)} "
                         f"muscles ({', '.join(m.muscles)})")
    res = run_lsl(m, lsl_in, lsl_out, duration=duration, mvc=mv, kind=kind,
                  resolve_timeout=resolve_timeout)
    summary = {"lsl_in": lsl_in, "lsl_out": lsl_out or f"{lsl_in}-emgdz", **res.summary()}
    if json_out:
        echo_json(summary)
    else:
        typer.echo(f"published {res.n_rows} rows from {res.n_samples} samples; stream faults "
                   f"{res.stream_faults}, watchdog faults {res.watchdog_faults}")


@handle_errors
def stream(
    name: str = typer.Option("emgdz-emg", "--name", help="LSL stream name."),
    subject: int = typer.Option(1, "--subject", min=1, help="Subject number in the cohort."),
    seed: int = typer.Option(0, "--seed", help="Cohort seed."),
    duration: float = typer.Option(10.0, "--duration", min=1.0, help="Seconds of EMG."),
    packet: int = typer.Option(20, "--packet", min=1, help="Samples per LSL packet "
                               "(20 = 10 ms at 2 kHz)."),
    wait: float = typer.Option(0.0, "--wait", min=0.0, help="Seconds to wait for a "
                               "consumer before streaming."),
    json_out: bool = typer.Option(False, "--json", help="One JSON summary on stdout."),
):
    """Publish a simulated subject's raw EMG (random tracking, 2 kHz, 8 muscles, MVC in the
    stream description) as an LSL outlet, in real time. Extra: live (pylsl)."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.live.lsl import _pylsl, publish_emg

    _pylsl()                                        # fail before simulating
    data, fs, labels, mvc = simulated_raw(subject, seed, duration)
    info = publish_emg(data, fs, name, labels=labels, packet=packet, mvc=mvc,
                       wait_for_consumer=wait)
    info = {"name": name, "fs": fs, "channels": list(labels), **info}
    if json_out:
        echo_json(info)
    else:
        typer.echo(f"streamed {info['n_samples']} samples ({info['seconds']:.1f} s) as "
                   f"{name!r}")


def simulated_raw(subject: int, seed: int, duration: float):
    """Raw EMG (n, 8), its rate, channel labels and the subject's MVC."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.emg import mvc_from_recordings

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.sim.cohort import cohort_specs

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.sim.subject import SimSettings, simulate_subject

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.sim.tasks import TaskSettings

    spec = cohort_specs(subject, seed=seed)[subject - 1]
    settings = SimSettings(tasks=TaskSettings(duration=float(duration)))
    subj = simulate_subject(spec, n_trials=1, raw=True, settings=settings)
    tr = subj.trials[0]
    fs_raw = tr.fs_raw
    assert tr.emg_raw is not None and fs_raw is not None  # internal: simulated with raw=True
    mvc = mvc_from_recordings([r.emg_raw for r in subj.mvc], fs_raw, channels=tr.muscles)
    return tr.emg_raw, float(fs_raw), list(tr.muscles), mvc
