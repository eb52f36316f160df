"""``emgdz evaluate``: every experiment of the paper, figures, tables and a report.

The default data is an embedded simulated cohort, generated deterministically on first use
and cached in the user cache directory (``$EMGDZ_CACHE_DIR`` or ``~/.cache/emgdz``) keyed
by seed, size, emgdz version and simulator version (``emgdz.sim.SIM_VERSION``);
``data=DIR`` uses a dataset in the public layout. The closed-loop experiment always runs on
simulated subjects (it needs a human in the loop).

A run folder is keyed by its settings (``<out>/evaluate/<kind>-<hash>``), so rerunning the
same command resumes: finished jobs are loaded, partial ones redone.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import re
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from emgdz import __version__
from emgdz._core.io import atomic_write_text, check_output, remove_stale
from emgdz._core.validation import check_option
from emgdz._core.workers import cores
from emgdz.runs import RunDir
from emgdz.sim.human import HumanParams, from_overrides, overrides_of

log = logging.getLogger("emgdz")

KINDS = ("all", "guarantee", "assistance", "sca", "thresholds", "validate")


@dataclass(frozen=True)
class EvalConfig:
    """Settings of an evaluation (``quick`` picks the reduced defaults)."""

    quick: bool = False
    seed: int = 0
    data: str | None = None
    subjects: int | None = None           # experiment 1 subjects (None: all / 17)
    trials: int = 10
    duration: float | None = None         # s per random-tracking trial (None: 30 / 15)
    models: tuple[str, ...] = ("mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm")
    assist_subjects: int | None = None    # experiment 2 subjects (None: 5 / 2)
    assist_tasks: tuple[str, ...] = ("ptt", "ltt", "rr", "pp")
    #: experiment 1's envelope kinds; the first is the primary one (figures, headline)
    envelopes: tuple[str, ...] = ("causal", "zero-phase")
    executor: str = "process"
    jobs: int = field(default_factory=cores)     # affinity mask and CPU quota
    address: str | None = None
    #: SubmititOptions fields for --executor slurm / submitit-local (not part of the key)
    submitit: tuple[tuple[str, object], ...] = ()
    #: per family, fields of ModelConfig that differ from configs/models/<family>.yaml
    model_overrides: dict = field(default_factory=dict)
    #: the simulated human of experiment 2: a HumanParams (the CLI's ``human`` section), or
    #: a mapping of fields that differ from the documented model ({}: none)
    human: HumanParams | dict = field(default_factory=dict)

    def resolved(self) -> EvalConfig:
        h = self.human
        human = h if isinstance(h, HumanParams) else from_overrides(h)
        overrides_of(human)                               # before any output exists
        q = self.quick
        return EvalConfig(
            quick=q, seed=self.seed, data=self.data,
            subjects=self.subjects or (4 if q else 17), trials=self.trials,
            duration=self.duration or (15.0 if q else 30.0), models=tuple(self.models),
            assist_subjects=self.assist_subjects or (2 if q else 5),
            assist_tasks=tuple(self.assist_tasks), envelopes=tuple(self.envelopes),
            executor=self.executor, jobs=self.jobs, address=self.address,
            submitit=tuple(self.submitit), model_overrides=dict(self.model_overrides),
            human=human)

    def submitit_options(self):
        from emgdz.experiments.sweep import SubmititOptions

        return SubmititOptions(**dict(self.submitit))

    def key(self, kind: str) -> str:
        d = asdict(self.resolved())                       # the overrides, as keys held them
        h = self.human
        d["human"] = dict(h) if isinstance(h, dict) else overrides_of(h)
        for k in ("executor", "jobs", "address", "submitit"):
            d.pop(k)
        for k in ("model_overrides", "human"):           # keys of runs without overrides
            if not d[k]:                                  # stay what they were
                d.pop(k)
        from emgdz.sim import SIM_VERSION

        h = hashlib.sha256(json.dumps([kind, d, __version__, SIM_VERSION],
                                      sort_keys=True).encode())
        return f"{kind}-{'quick-' if self.quick else ''}seed{self.seed}-{h.hexdigest()[:8]}"


def cache_dir() -> Path:
    return Path(os.environ.get("EMGDZ_CACHE_DIR") or Path.home() / ".cache" / "emgdz")


def default_cohort(n_subjects: int, n_trials: int, duration: float, seed: int) -> Path:
    """The embedded default cohort (with the four test tasks), simulated once and cached."""
    from emgdz.sim import SIM_VERSION
    from emgdz.sim.cohort import simulate_cohort
    from emgdz.sim.tasks import TEST_TASKS

    name = (f"cohort-v{__version__}-sim{SIM_VERSION}-seed{seed}-{n_subjects}x{n_trials}-"
            f"{duration:g}s")
    root = cache_dir() / name
    if (root / ".complete").is_file():
        return root
    # temporaries of a build that was killed (their process is gone): <name>.tmp<pid> and
    # what simulate_cohort left beside it (.<name>.tmp<pid>.lock, .<name>.tmp<pid>.tmp-...)
    remove_stale(cache_dir(), rf"\.?{re.escape(name)}\.tmp(?P<pid>\d+)(\..*)?")
    log.info("simulating the default cohort (%d subjects x %d trials, cached in %s)",
             n_subjects, n_trials, root)
    tmp = root.with_name(root.name + f".tmp{os.getpid()}")
    simulate_cohort(n_subjects, n_trials, seed=seed, tasks=TEST_TASKS, out=tmp,
                    duration=duration, overwrite=True)
    atomic_write_text(tmp / ".complete", "ok\n")
    import shutil

    if (root / ".complete").is_file():      # another process finished first
        shutil.rmtree(tmp)
    else:
        if root.exists():                   # an incomplete leftover of an old version
            shutil.rmtree(root)
        os.replace(tmp, root)
    return root


def evaluate(kind: str = "all", config: EvalConfig = EvalConfig(), out: str | Path = "runs",
             progress: bool = False) -> Path:
    """Run ``kind`` (all, guarantee, assistance, sca); return the run folder with
    ``report.md``, tables (CSV + Parquet) and ``figures/`` (PNG + PDF)."""
    check_option("kind", kind, KINDS)
    cfg = config.resolved()
    check_output(out, expect="dir", inputs=[cfg.data])
    if cfg.data and kind in ("all", "guarantee", "sca"):
        _check_data(Path(cfg.data), cfg.subjects)       # a bad file fails before any output
    t0 = time.perf_counter()
    run = RunDir.create(out, "evaluate", run_id=config.key(kind), config=asdict(cfg),
                        seed=cfg.seed)
    res: dict = {"kind": kind, "config": asdict(cfg)}
    pool = contextlib.ExitStack()
    try:
        pool.enter_context(_pool(cfg))          # shared by every sweep of this run
        if kind in ("all", "guarantee", "sca"):
            data = Path(cfg.data) if cfg.data else default_cohort(
                cfg.subjects, cfg.trials, cfg.duration, cfg.seed)
            res["data"] = str(data)
            _experiment1(run, data, cfg, kind, res, progress)
        if kind in ("all", "assistance"):
            _experiment2(run, cfg, res, progress)
        if kind == "validate":                   # the human model, before the paper's runs
            from emgdz.experiments.validate import run_validate_experiment

            run_validate_experiment(run, cfg, res, progress)
        if kind == "thresholds":                 # beyond the paper: not part of "all"
            from emgdz.experiments.thresholds import run_thresholds_experiment

            data = Path(cfg.data) if cfg.data else default_cohort(
                cfg.subjects, cfg.trials, cfg.duration, cfg.seed)
            res["data"] = str(data)
            run_thresholds_experiment(run, data, cfg, res, progress)
        res["seconds"] = round(time.perf_counter() - t0, 1)
        from emgdz.experiments.report import write_report

        write_report(run, res)
        run.write_json("metrics.json", _summary(res))
        log.info("evaluation %s finished in %.1f s: %s", kind, res["seconds"],
                 run.path / "report.md")
        run.finish()                                # the done marker, last
    finally:
        pool.close()
        run.close()
    return run.path


def _check_data(data: Path, n_subjects: int) -> None:
    """Read (and so validate) the files experiment 1 will read, before a run folder exists:
    the first ``n_subjects`` subjects, MJ and the test-task protocols, without raw EMG."""
    from emgdz.data import load_quesada
    from emgdz.data.quesada import _subject_dirs
    from emgdz.sim.tasks import TEST_TASKS

    if not data.is_dir():
        from emgdz.data import EMGFileError

        raise EMGFileError(data, "dataset folder does not exist")
    for sdir in _subject_dirs(data)[:n_subjects]:
        protocols = ["MJ"] + [t.upper() for t in TEST_TASKS if (sdir / t.upper()).is_dir()]
        load_quesada(data, subjects=[sdir.name], protocol=protocols, raw=False, mvc=False)


def _summary(res: dict) -> dict:
    return {k: v for k, v in res.items() if not isinstance(v, (pd.DataFrame, dict))
            or k in ("orderings", "violations_total")}


def _open_pool():
    """The process pool of this run (:func:`_pool`), or None when it runs without one."""
    from emgdz.experiments.sweep import _OPEN_POOL

    return _OPEN_POOL.get("ex")


def _calibration(data: Path, sids) -> pd.DataFrame:
    """The calibration table (:func:`emgdz.experiments.calibration.calibration_table`) of
    the subjects' random-tracking trials; run in a worker of the pool."""
    from emgdz.data import load_quesada
    from emgdz.experiments.calibration import calibration_table

    mj = load_quesada(data, subjects=sids, protocol=["MJ"], raw=False, mvc=False)
    return calibration_table(mj.trials())


def _pool(cfg: EvalConfig):
    """One local process pool for every sweep of the run (``--executor process`` with
    more than one job: workers forked once, torch imported once); else nothing."""
    import contextlib

    if cfg.executor == "process" and int(cfg.jobs) > 1:
        from emgdz.experiments.sweep import process_pool

        return process_pool(int(cfg.jobs))
    return contextlib.nullcontext()


def _experiment1(run: RunDir, data: Path, cfg: EvalConfig, kind: str, res: dict,
                 progress: bool) -> None:
    from emgdz.data.quesada import _subject_dirs
    from emgdz.experiments import paper
    from emgdz.experiments.guarantee import ERROR_BINS, run_guarantee, violations
    from emgdz.experiments.sweep import Job, load_arrays
    from emgdz.plots import paper as figs

    sids = [p.name for p in _subject_dirs(data)][: cfg.subjects]
    models = list(cfg.models) if kind != "sca" else ["4hnn"]
    from emgdz.data.schema import ENVELOPE_KINDS

    for e in cfg.envelopes:
        check_option("envelopes", e, list(ENVELOPE_KINDS))
    primary = cfg.envelopes[0]
    envelopes = cfg.envelopes if kind != "sca" else (primary,)
    # the input statistics of the random-tracking (training-protocol) trials beside their
    # sources: the simulated cohort's calibration, or the real data's own statistics. It
    # needs none of the sweep's results: in a pool it is queued behind the sweep's tasks
    # (the first worker the sweep leaves idle computes it), not run alone after them
    pool = _open_pool()
    calibration = []

    def queue_calibration(ex):
        if ex is pool:
            calibration.append(pool.submit(_calibration, data, sids))

    df_all, hists_all = run_guarantee(data, run.path, models=models, subjects=sids,
                                      seed=cfg.seed, executor=cfg.executor, n_jobs=cfg.jobs,
                                      address=cfg.address, progress=progress,
                                      envelopes=envelopes,
                                      submitit=cfg.submitit_options(),
                                      model_overrides=cfg.model_overrides,
                                      then=queue_calibration)
    if not calibration and pool is not None:        # nothing ran: every job was done
        queue_calibration(pool)
    run.write_table(df_all, "tables/guarantee_rows")
    # figures, violations and the paper comparison use the primary kind; the envelope
    # comparison table puts the kinds side by side
    df = df_all[df_all.envelope == primary].reset_index(drop=True)
    hists = {(s, m): h for (s, m, e), h in hists_all.items() if e == primary}
    res["guarantee"] = df
    res["guarantee_all"] = df_all
    res["envelope"] = primary
    viol = violations(df)
    res["violations"] = viol
    run.write_table(viol, "tables/guarantee_violations")
    test = df[df.split == "test"]
    specs = []                              # (name, draw, args, kwargs), drawn together

    def figure(name, draw, *args, **kwargs):
        specs.append((name, draw, args, kwargs))

    if kind != "sca":
        figure("guarantee_a", figs.guarantee_a, test)
        figure("guarantee_b", figs.guarantee_b, test)
        figure("error_distributions", figs.error_distributions,
               {"hists": hists, "bins": ERROR_BINS, "rows": test})
        figure("pci_per_model", figs.pci_per_model, test, paper.PCI)
        if (df.split != "test").any():
            figure("unseen_tasks", figs.unseen_tasks, df)
    figure("sca_vs_dza", figs.sca_vs_dza, test)
    from emgdz.experiments.guarantee import job_kind
    from emgdz.plots import guarantee_online as gfigs

    model = "4hnn" if "4hnn" in models else models[0]
    arrays = load_arrays(run.path, Job(job_kind(primary), sids[0], model, cfg.seed))
    if kind != "sca":
        acfs = {s: load_arrays(run.path, Job(job_kind(primary), s, model, cfg.seed))
                for s in sids}
        figure("error_diagnostics", gfigs.error_diagnostics, acfs,
               test[test.model == model], model=model, fs=100.0)
        figure("assistance_given", gfigs.assistance_given, test)
    if arrays:
        row = test[(test.subject == sids[0]) & (test.model == model)
                   & (test.joint == "shoulder_elv")].iloc[0]
        figure("assistance_types", figs.assistance_types,
               {"tau_h": arrays["tau_h"][:, 0], "tau_hat": arrays["tau_hat"][:, 0],
                "t_dz": float(row.t_dz), "subject": sids[0], "model": model,
                "joint": "shoulder_elv"})
    run.figures(specs, executor=pool)
    from emgdz.experiments.calibration import write_calibration_table

    table = calibration[0].result() if calibration else _calibration(data, sids)
    res["calibration"] = write_calibration_table(table, run)


def _experiment2(run: RunDir, cfg: EvalConfig, res: dict, progress: bool) -> None:
    from emgdz.experiments.assistance import orderings, run_assistance
    from emgdz.plots import paper as figs

    # with two envelope kinds, the same closed loop with a model trained on the other one
    # (zero-phase): what the paper's offline bound says about the online error
    # (experiment-2 tables only); both variants run in one sweep
    other = (cfg.envelopes[1] if len(cfg.envelopes) > 1 and cfg.envelopes[1] != "causal"
             else None)
    out = run_assistance(run.path, n_subjects=cfg.assist_subjects, seed=cfg.seed,
                         cohort_seed=cfg.seed, duration=cfg.duration,
                         tasks=cfg.assist_tasks, executor=cfg.executor,
                         n_jobs=cfg.jobs, address=cfg.address, progress=progress,
                         submitit=cfg.submitit_options(), human=cfg.human,
                         model_overrides=cfg.model_overrides,
                         also=[(other, ("dza", "da", "tr"))] if other else ())
    (df, thresholds), *rest = out if other else [out]
    res["assistance"] = df
    res["thresholds"] = thresholds
    res["orderings"] = orderings(df)
    flat = df.drop(columns=["emg_mean", "emg_max", "tau_h_abs_mean"]).assign(
        tau_h_abs_shoulder=[v[0] for v in df.tau_h_abs_mean],
        tau_h_abs_elbow=[v[1] for v in df.tau_h_abs_mean])
    res["assistance_flat"] = flat
    if other:
        df_o = rest[0][0]
        flat_o = df_o.drop(columns=["emg_mean", "emg_max", "tau_h_abs_mean"])
        res["assistance_other"] = flat_o
        run.write_table(flat_o, f"tables/assistance_{other}")
    run.write_table(flat, "tables/assistance")
    from emgdz.plots import guarantee_online as gfigs

    run.figures([("assistance", figs.assistance_figure, (df,), {}),
                 ("online_vs_offline", gfigs.online_vs_offline, (df,), {})],
                executor=_open_pool())
    atomic_write_text(run.file("tables/thresholds.json"), json.dumps(thresholds, indent=1))


__all__ = ["EvalConfig", "default_cohort", "evaluate"]
