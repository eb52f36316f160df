"""``emgdz evaluate``: reproduce the paper's figures and tables with a report."""

from __future__ import annotations

import inspect
import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer

from emgdz.cli.common import check_given_paths, echo_json, handle_errors, progress_enabled
from emgdz.cli.config import ConfigFile, Sets
from emgdz.models.families import FAMILIES, family
from emgdz.registry import EXPERIMENTS, experiment

app = typer.Typer(help="Reproduce the paper: `emgdz evaluate` runs everything; the "
                       "subcommands run one experiment.", invoke_without_command=True)

Out = Annotated[Path, typer.Option("--out", help="Root of run directories.")]
Seed = Annotated[int, typer.Option("--seed", min=0, max=2**32 - 1,
                                   help="Seed of the cohort and the training.")]
Quick = Annotated[bool, typer.Option("--quick", help="Reduced version for a first look "
                                                     "(few subjects, short trials, causal "
                                                     "envelopes only).")]
Data = Annotated[Path | None, typer.Option("--data", help="Dataset in the public layout "
                                           "(default: the embedded simulated cohort).")]
Subjects = Annotated[int | None, typer.Option("--subjects", min=1, help="Number of subjects "
                                              "(experiment 1: 17; experiment 2: 5).")]
Models = Annotated[str, typer.Option("--models", help="Comma-separated model families.")]
Executor = Annotated[str, typer.Option("--executor", help="'process', 'dask', 'slurm' "
                                      "(submitit) or 'submitit-local'.")]
Jobs = Annotated[int, typer.Option("--jobs", min=1, help="Worker processes (process "
                                                         "executor).")]
Address = Annotated[str | None, typer.Option("--address", help="dask scheduler address, "
                                             "tcp://HOST:PORT.")]
Partition = Annotated[str | None, typer.Option("--partition", help="SLURM partition "
                                              "(--executor slurm).")]
TimeMin = Annotated[int, typer.Option("--time", min=1, help="Minutes per job (--executor "
                                      "slurm / submitit-local).")]
MemGb = Annotated[float, typer.Option("--mem", min=0.1, help="GB of memory per job "
                                      "(--executor slurm).")]
Body = Annotated[str, typer.Option("--body", help="The arm the simulated human drives in "
                                  "experiment 2: 'emgdz' (its own), 'myoarm' or 'myoelbow' "
                                  "(MuJoCo / MyoSuite; the 'mujoco' extra).")]
Json = Annotated[bool, typer.Option("--json", help="Print the summary as one JSON document.")]
ALL = ",".join(FAMILIES)


def _run(kind, out, seed, quick, data, subjects, models, executor, jobs, address, json_out,
         partition=None, time_min=60, mem_gb=4.0, config=None, sets=None, body="emgdz"):
    check_given_paths((data, "dataset folder does not exist"))     # before the imports
    if body != "emgdz":
        # lazy: the CLI parses its arguments before importing the library
        from emgdz.sim.mujoco_model import check_body, require_mujoco

        check_body(body, "--body")
        if kind not in ("assistance", "validate"):
            raise ValueError(f"--body {body}: a MuJoCo body runs 'emgdz evaluate "
                             "assistance', 'validate' and 'robustness' only (so far)")
        require_mujoco(body)                            # one line naming the extra
    for m in (m.strip() for m in models.split(",")):
        if m:
            family(m)                                 # an unknown model: before them too
    # lazy: the CLI parses its arguments before importing the library
    from emgdz._core.validation import check_option

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.cli.config import changed, default_sections

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.evaluate import EvalConfig, evaluate

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.experiments.sweep import EXECUTORS

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.overrides import resolve

    check_option("--executor", executor, list(EXECUTORS))   # the flag's own message first
    names = tuple(m.strip() for m in models.split(",") if m.strip())
    if not names:
        raise ValueError(f"--models {models!r} names no model: give a comma-separated list "
                         f"of {list(FAMILIES)}")
    kw = {}
    if kind == "assistance":
        kw["assist_subjects"] = subjects
    else:
        kw["subjects"] = subjects
    cfg = EvalConfig(quick=quick, seed=seed, data=str(data) if data else None,
                     models=names,
                     executor=executor, jobs=jobs, address=address,
                     submitit=(("partition", partition), ("time_min", time_min),
                               ("mem_gb", mem_gb)), body=body, **kw)
    cfg.submitit_options()                                # bad resources fail fast
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.models.config import model_config

    for m in cfg.models:
        model_config(m)                                   # unknown names fail fast
    # defaults < command-line options < --config < --set
    defaults = default_sections("evaluate")
    sections = resolve({**defaults, "evaluate": cfg}, config=config, sets=sets or (),
                       command="emgdz evaluate")
    for derived, where in (("model_overrides", "models.FAMILY.KEY"), ("human", "human.KEY")):
        if getattr(sections["evaluate"], derived) != getattr(cfg, derived):
            raise ValueError(f"evaluate.{derived} is derived from the other sections: set "
                             f"{where} instead")
    model_over = {}
    for fam, mc in sections["models"].items():
        diff = changed(mc, defaults["models"][fam])
        if "family" in diff:
            raise ValueError(f"models.{fam}.family cannot be overridden")
        if diff:
            model_over[fam] = diff
    cfg = replace(sections["evaluate"], model_overrides=model_over,
                  human=sections["human"])
    path = evaluate(kind, cfg, out, progress=progress_enabled(json_out))
    if json_out:

        # lazy: the CLI parses its arguments before importing the library
        from emgdz._core.io import require_complete

        require_complete(path)
        echo_json({"run": str(path), "report": str(path / "report.md"),
                   "report_html": str(path / "report.html"),
                   **json.loads((path / "metrics.json").read_text())})
    else:
        typer.echo(f"report: {path / 'report.md'} (and report.html, figures inline)")


#: _run's parameters after ``kind``, in order: the names of every experiment command's options
_RUN_ARGS = tuple(inspect.signature(_run).parameters)[1:]


def _given(ctx: Any) -> dict:
    """The options given on the command line to ``ctx``'s command (not defaults); ``ctx`` a
    click context (typer's own or its parent's, of typer's vendored click: the parameter
    sources are compared by name)."""
    def given(k: str) -> bool:
        src = ctx.get_parameter_source(k)
        return src is not None and src.name not in ("DEFAULT", "DEFAULT_MAP")

    return {k: v for k, v in ctx.params.items() if given(k)}


def _command(kind: str):
    @handle_errors
    def cmd(ctx: typer.Context, out: Out = Path("runs"), seed: Seed = 0, quick: Quick = False,
            data: Data = None, subjects: Subjects = None, models: Models = ALL,
            executor: Executor = "process", jobs: Jobs = 2, address: Address = None,
            partition: Partition = None, time_min: TimeMin = 60, mem_gb: MemGb = 4.0,
            json_out: Json = False, config: ConfigFile = None, sets: Sets = None,
            body: Body = "emgdz"):
        # options given before the subcommand (`emgdz evaluate --quick assistance`) apply
        # too; the subcommand's own win where both are given
        o = {**ctx.params, **(_given(ctx.parent) if ctx.parent else {}), **_given(ctx)}
        _run(kind, *(o[name] for name in _RUN_ARGS))    # the options are _run's parameters

    cmd.__doc__ = experiment(kind).help
    return cmd


for _exp in EXPERIMENTS:
    if _exp.run is not None:               # robustness has a command of its own, below
        app.command(_exp.name)(_command(_exp.name))


@app.callback()
@handle_errors
def evaluate_all(ctx: typer.Context, out: Out = Path("runs"), seed: Seed = 0,
                 quick: Quick = False, data: Data = None, subjects: Subjects = None,
                 models: Models = ALL, executor: Executor = "process", jobs: Jobs = 2,
                 address: Address = None, partition: Partition = None,
                 time_min: TimeMin = 60, mem_gb: MemGb = 4.0, json_out: Json = False,
                 config: ConfigFile = None, sets: Sets = None, body: Body = "emgdz"):
    """Run every experiment (the paper's figures and a report) when no subcommand is given.

    --config / --set change the evaluation (evaluate.*), the model families (models.4hnn.*)
    and the simulated human (human.*); see `emgdz config show evaluate`. Precedence:
    defaults < options < --config < --set.
    """
    if ctx.invoked_subcommand is None:
        _run("all", out, seed, quick, data, subjects, models, executor, jobs, address,
             json_out, partition, time_min, mem_gb, config, sets, body)


@app.command("robustness")
@handle_errors
def robustness(out: Out = Path("runs"), seed: Seed = 0,
               quick: Annotated[bool, typer.Option("--quick", help="Tiny run for a first "
                                                   "look (8 draws, 1 subject, 15-s training "
                                                   "trials).")] = False,
               draws: Annotated[int | None, typer.Option(
                   "--draws", help="Human models drawn over the ranges (default 32; quick "
                                   "8; a power of 2 keeps the Sobol sample balanced).")] = None,
               subjects: Annotated[int | None, typer.Option(
                   "--subjects", help="Simulated subjects per draw (default 2; quick "
                                      "1).")] = None,
               duration: Annotated[float | None, typer.Option(
                   "--duration", help="Seconds per training random-tracking trial (default "
                                      "30; quick 15).")] = None,
               tasks: Annotated[str, typer.Option("--tasks", help="Comma-separated test "
                                                  "tasks.")] = "ptt,ltt,rr,pp",
               method: Annotated[str, typer.Option("--method", help="'lhs' (Latin "
                                                   "hypercube, optimised for low input "
                                                   "correlation) or 'sobol' (scrambled).")]
               = "lhs",
               executor: Executor = "process",
               jobs: Annotated[int, typer.Option("--jobs", "--n-jobs", help="Worker processes "
                                                 "(process executor).")] = 2,
               address: Address = None, json_out: Json = False, body: Body = "emgdz"):
    """Beyond the paper: experiment 2 (TR, DZA, DA; 4HNN) on many plausible simulated
    humans drawn over literature ranges (emgdz.experiments.robustness.RANGES): for each of
    the paper's orderings, the fraction of draws where it holds with a 95 % interval, and
    the parameters that drive each outcome."""
    # lazy: the CLI parses its arguments before importing the library
    from emgdz.evaluate import run_robustness

    # lazy: the CLI parses its arguments before importing the library
    from emgdz.experiments.robustness import RobustnessConfig

    for name, v in (("--draws", draws), ("--subjects", subjects), ("--jobs", jobs)):
        if v is not None and v < 1:
            raise ValueError(f"{name} ({v}) must be a positive integer")
    if body != "emgdz":
        # lazy: the CLI parses its arguments before importing the library
        from emgdz.sim.mujoco_model import check_body, require_mujoco

        require_mujoco(check_body(body, "--body"))      # one line naming the extra
    cfg = RobustnessConfig(quick=quick, draws=draws, subjects=subjects, duration=duration,
                           tasks=tuple(t.strip() for t in tasks.split(",") if t.strip()),
                           seed=seed, method=method, executor=executor, jobs=jobs,
                           address=address, body=body)
    cfg.check()
    path = run_robustness(cfg, out, progress=progress_enabled(json_out))
    if json_out:

        echo_json({"run": str(path), "report": str(path / "report.md"),
                   **json.loads((path / "metrics.json").read_text())})
    else:
        typer.echo(f"report: {path / 'report.md'}; tables: {path / 'tables'}")
