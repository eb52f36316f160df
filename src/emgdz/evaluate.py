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
import math
import os
import re
import shutil
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

# the simulator version is read when a key is made (tests and studies may change it)
import emgdz.sim
from emgdz import __version__
from emgdz._core.cache import cache_dir
from emgdz._core.io import atomic_write_text, check_output, remove_stale
from emgdz._core.validation import check_option, filled
from emgdz._core.workers import cores
from emgdz.experiments import paper
from emgdz.experiments.sweep import (
    _OPEN_POOL,
    EXECUTORS,
    Background,
    Job,
    SubmititOptions,
    after_submitted,
    check_executor,
    load_arrays,
    process_pool,
)
from emgdz.models.config import MODEL_NAMES
from emgdz.plots import guarantee_online as gfigs
from emgdz.registry import (
    ALL,
    EXPERIMENTS,
    KINDS,
    Experiment,
    _experiments,
    experiment,
    report_sections,
    report_title,
)
from emgdz.runs import RunDir
from emgdz.sim.human import HumanParams, from_overrides, overrides_of
from emgdz.sim.mujoco_model import BODIES

if TYPE_CHECKING:
    import pandas as pd

    from emgdz.experiments.robustness import RobustnessConfig

log = logging.getLogger("emgdz")
#: The largest seed (the training seeds numpy's legacy generator, which takes < 2**32; the
#: same bound as ``emgdz.workflows.SEED_MAX``, a layer above)
SEED_MAX = 2**32 - 1

@dataclass(frozen=True)
class EvalConfig:
    """Settings of an evaluation (``quick`` picks the reduced defaults)."""

    quick: bool = False
    seed: int = 0
    data: str | None = None
    subjects: int | None = None           # experiment 1 subjects (None: all / 17)
    trials: int = 10
    duration: float | None = None         # s per random-tracking trial (None: 30 / 15)
    models: tuple[str, ...] = MODEL_NAMES
    assist_subjects: int | None = None    # experiment 2 subjects (None: 5 / 2)
    assist_tasks: tuple[str, ...] = ("ptt", "ltt", "rr", "pp")
    #: experiment 1's envelope kinds; the first is the primary one (figures, headline).
    #: None: causal and zero-phase (the comparison of the two), causal only with ``quick``
    envelopes: tuple[str, ...] | None = None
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
    #: the arm experiment 2's human drives (:data:`emgdz.sim.mujoco_model.BODIES`)
    body: str = "emgdz"

    def __post_init__(self) -> None:
        """Check the ranges of the settings (the one place: flags, ``--config`` and
        ``--set`` all build an EvalConfig); each error names ``evaluate.KEY``, the value
        and the allowed range."""
        for name, lo in (("seed", 0), ("jobs", 1), ("trials", 1), ("subjects", 1),
                         ("assist_subjects", 1)):
            v = getattr(self, name)
            if v is None and name in ("subjects", "assist_subjects"):
                continue
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ValueError(f"evaluate.{name} = {v!r} must be an integer >= {lo}")
        if self.seed > SEED_MAX:
            raise ValueError(f"evaluate.seed = {self.seed!r} must be an integer in [0, "
                             f"{SEED_MAX}]")
        if self.duration is not None and not (isinstance(self.duration, (int, float))
                                              and 0 < self.duration < math.inf):
            raise ValueError(f"evaluate.duration = {self.duration!r} must be a finite "
                             f"number of seconds > 0")
        check_option("evaluate.executor", self.executor, EXECUTORS)
        check_option("evaluate.body", self.body, BODIES)
        if not self.models:
            raise ValueError(f"evaluate.models is empty: give at least one of "
                             f"{list(MODEL_NAMES)}")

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
            assist_tasks=tuple(self.assist_tasks),
            envelopes=tuple(self.envelopes) if self.envelopes else
            (("causal",) if q else ("causal", "zero-phase")),
            executor=self.executor, jobs=self.jobs, address=self.address,
            submitit=tuple(self.submitit), model_overrides=dict(self.model_overrides),
            human=human, body=self.body)

    def submitit_options(self):
        return SubmititOptions(**dict(self.submitit))

    def key(self, kind: str) -> str:
        """The run id of a run of ``kind`` with these settings:
        ``<kind>-[quick-]seed<seed>-<8 hex digits>``, the digits a SHA-256 of ``kind``, the
        resolved settings (less ``executor``, ``jobs``, ``address`` and ``submitit``, and less
        ``model_overrides`` and ``human`` when empty), the emgdz version and
        :data:`emgdz.sim.SIM_VERSION`. The same settings give the same id, so a rerun reuses
        (resumes) its run folder.

        Parameters
        ----------
        kind : str
            ``all`` or an experiment's name (:data:`KINDS`).

        Returns
        -------
        str

        Raises
        ------
        ValueError
            On an invalid ``human`` override (:func:`emgdz.sim.human.from_overrides`).
        """
        d = asdict(self.resolved())                       # the overrides, as keys held them
        h = self.human
        d["human"] = dict(h) if isinstance(h, dict) else overrides_of(h)
        for k in ("executor", "jobs", "address", "submitit"):
            d.pop(k)
        for k in ("model_overrides", "human"):           # keys of runs without overrides
            if not d[k]:                                  # stay what they were
                d.pop(k)
        if d["body"] == "emgdz":                          # so do those on emgdz's body
            d.pop("body")

        digest = hashlib.sha256(json.dumps([kind, d, __version__, emgdz.sim.SIM_VERSION],
                                           sort_keys=True).encode())
        return (f"{kind}-{'quick-' if self.quick else ''}seed{self.seed}-"
                f"{digest.hexdigest()[:8]}")


def default_cohort(n_subjects: int, n_trials: int, duration: float, seed: int,
                   tasks: tuple[str, ...] | None = None) -> Path:
    """The embedded default cohort (with the four test tasks), simulated once and cached.

    Parameters
    ----------
    n_subjects : int
        Simulated subjects.
    n_trials : int
        Random-tracking trials per subject.
    duration : float
        Seconds per random-tracking trial.
    seed : int
        The cohort's seed.
    tasks : tuple of str, optional
        Its test-task trials (:func:`emgdz.sim.cohort.simulate_cohort`; default
        :data:`emgdz.sim.tasks.TEST_TASKS`, once each); other tasks name another folder.

    Returns
    -------
    pathlib.Path
        The cohort's folder under :func:`cache_dir` (``$EMGDZ_CACHE_DIR`` or
        ``~/.cache/emgdz``), named by the emgdz and simulator versions and these settings;
        an existing complete one is reused.
    """
    # lazy: numba, pandas, pyarrow, scipy (importing this module does not load it)
    from emgdz.sim.cohort import simulate_cohort
    from emgdz.sim.tasks import TEST_TASKS  # lazy: scipy (importing this module does not load it)

    tasks = TEST_TASKS if tasks is None else tuple(tasks)
    name = (f"cohort-v{__version__}-sim{emgdz.sim.SIM_VERSION}-seed{seed}-{n_subjects}x{n_trials}-"
            f"{duration:g}s")
    if tasks != tuple(TEST_TASKS):
        name += "-tasks" + hashlib.sha256(",".join(tasks).encode()).hexdigest()[:8]
    root = cache_dir() / name
    if (root / ".complete").is_file():
        return root
    # temporaries of a build that was killed (their process is gone): <name>.tmp<pid> and
    # what simulate_cohort left beside it (.<name>.tmp<pid>.lock, .<name>.tmp<pid>.tmp-...)
    remove_stale(cache_dir(), rf"\.?{re.escape(name)}\.tmp(?P<pid>\d+)(\..*)?")
    log.info("simulating the default cohort (%d subjects x %d trials, cached in %s)",
             n_subjects, n_trials, root)
    tmp = root.with_name(root.name + f".tmp{os.getpid()}")
    simulate_cohort(n_subjects, n_trials, seed=seed, tasks=tasks, out=tmp,
                    duration=duration, overwrite=True)
    atomic_write_text(tmp / ".complete", "ok\n")

    if (root / ".complete").is_file():      # another process finished first
        shutil.rmtree(tmp)
    else:
        if root.exists():                   # an incomplete leftover of an old version
            shutil.rmtree(root)
        os.replace(tmp, root)
    return root


def evaluate(kind: str = "all", config: EvalConfig = EvalConfig(), out: str | Path = "runs",
             progress: bool = False) -> Path:
    """Run ``kind`` (``all`` or an entry of :data:`EXPERIMENTS`).

    Parameters
    ----------
    kind : str
        ``all`` (the paper's experiments, :data:`ALL`) or one experiment's name.
    config : EvalConfig
        The settings; ``quick`` picks the reduced defaults.
    out : path
        Root of the run folders.
    progress : bool
        Show progress bars.

    Returns
    -------
    Path
        The run folder with ``report.md``, tables (CSV + Parquet) and ``figures/`` (PNG +
        PDF).
    """
    check_option("kind", kind, KINDS)
    exps = _experiments(kind)
    cfg = config.resolved()
    if cfg.body != "emgdz":
        if kind not in ("assistance", "validate"):
            raise ValueError(f"evaluate.body = {cfg.body!r}: a MuJoCo body runs "
                             "'emgdz evaluate assistance' and 'validate' only (so far)")
        # lazy: the optional extra is imported only for a MuJoCo body
        from emgdz.sim.mujoco_model import require_mujoco

        require_mujoco(cfg.body)                         # one line, before any output
    check_output(out, expect="dir", inputs=[cfg.data])
    check_executor(cfg.executor, cfg.address)        # dask without a scheduler: no folder
    if cfg.data and any(e.checks_data for e in exps):
        # a bad file fails before any output
        _check_data(Path(cfg.data), filled("subjects", cfg.subjects))
    t0 = time.perf_counter()
    run = RunDir.create(out, "evaluate", run_id=config.key(kind), config=asdict(cfg),
                        seed=cfg.seed)
    res: dict = {"kind": kind, "config": asdict(cfg)}
    pool = contextlib.ExitStack()
    try:
        pool.enter_context(_pool(cfg))          # shared by every sweep of this run
        later = _later_sweeps(exps, run, cfg)
        if later:   # their jobs queue behind the first sweep's, not after its figures
            def start_later(ex) -> None:
                for b in later.values():
                    b.start(ex)

            pool.enter_context(after_submitted(start_later))
        for i, e in enumerate(exps, 1):
            if len(exps) > 1:                       # where a long run stands (issue 27)
                log.info("experiment %d/%d: %s (%.0f s elapsed)%s", i, len(exps), e.name,
                         time.perf_counter() - t0,
                         "; its jobs run beside the earlier ones" if
                         e.name in later and later[e.name].started else "")
            kw = {"sweep": later[e.name].result} if e.name in later else {}
            e.run_function()(run, cfg, res, progress, **kw)
        res["seconds"] = round(time.perf_counter() - t0, 1)
        from emgdz.report.writer import write_report  # lazy: optional dependency

        write_report(run, res, report_sections(kind), report_title(kind))
        run.write_json("metrics.json", _summary(res))
        log.info("evaluation %s finished in %.1f s: %s", kind, res["seconds"],
                 run.path / "report.md")
        run.finish()                                # the done marker, last
    except BaseException as exc:
        run.fail(exc)                               # never a folder like an unfinished run
        raise
    finally:
        pool.close()
        run.close()
    return run.path


def _later_sweeps(exps: list[Experiment], run: RunDir, cfg: EvalConfig
                  ) -> dict[str, Background]:
    """The sweeps of the experiments after the first that have one
    (:attr:`Experiment.sweep`), to start beside the first experiment's on the run's shared
    pool; none without a shared pool (one job, or another executor: each experiment
    then runs its jobs in turn)."""
    if len(exps) < 2 or _open_pool() is None:
        return {}
    return {e.name: Background(fn, run, cfg) for e in exps[1:]
            if (fn := e.sweep_function()) is not None}


def _dataset(cfg: EvalConfig, res: dict, tasks: tuple[str, ...] | None = None) -> Path:
    """Experiment 1's dataset: ``--data`` or the default cohort (simulated once; ``tasks``:
    its test-task trials, see :func:`default_cohort`)."""
    data = Path(cfg.data) if cfg.data else default_cohort(
        filled("subjects", cfg.subjects), cfg.trials, filled("duration", cfg.duration),
        cfg.seed, tasks)
    res["data"] = str(data)
    return data


def _run_guarantee(run: RunDir, cfg: EvalConfig, res: dict, progress: bool) -> None:
    _experiment1(run, _dataset(cfg, res), cfg, "guarantee", res, progress)


def _run_sca(run: RunDir, cfg: EvalConfig, res: dict, progress: bool) -> None:
    _experiment1(run, _dataset(cfg, res), cfg, "sca", res, progress)


def _run_thresholds(run: RunDir, cfg: EvalConfig, res: dict, progress: bool) -> None:
    # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
    from emgdz.experiments.thresholds import COHORT_TASKS, run_thresholds_experiment

    # its own default cohort: experiment 1's plus repeats of the test tasks (task shift)
    run_thresholds_experiment(run, _dataset(cfg, res, COHORT_TASKS), cfg, res, progress)


def _check_data(data: Path, n_subjects: int) -> None:
    """Read (and so validate) the files experiment 1 will read, before a run folder exists:
    the first ``n_subjects`` subjects, MJ and the test-task protocols, without raw EMG."""
    # lazy: pandas, pyarrow, scipy (importing this module does not load it)
    from emgdz.data import load_quesada

    # lazy: pandas, pyarrow, scipy (importing this module does not load it)
    from emgdz.data.quesada import _subject_dirs
    from emgdz.sim.tasks import TEST_TASKS  # lazy: scipy (importing this module does not load it)

    if not data.is_dir():
        # lazy: pandas, pyarrow, scipy (importing this module does not load it)
        from emgdz.data import EMGFileError

        raise EMGFileError(data, "dataset folder does not exist")
    for sdir in _subject_dirs(data)[:n_subjects]:
        protocols = ["MJ"] + [t.upper() for t in TEST_TASKS if (sdir / t.upper()).is_dir()]
        load_quesada(data, subjects=[sdir.name], protocol=protocols, raw=False, mvc=False)


def _summary(res: dict) -> dict:
    import pandas as pd  # lazy: the CLI lists the experiments without importing pandas

    return {k: v for k, v in res.items() if not isinstance(v, (pd.DataFrame, dict))
            or k in ("orderings", "violations_total")}


def _open_pool():
    """The process pool of this run (:func:`_pool`), or None when it runs without one."""

    return _OPEN_POOL.get("ex")


def _calibration(data: Path, sids, own_cohort: bool) -> pd.DataFrame:
    """The calibration table (:func:`emgdz.experiments.calibration.calibration_table`) of
    the subjects' random-tracking trials, with the isometric EMD protocol on emgdz's own
    cohort (``own_cohort``: simulated with the default settings, which the protocol
    rebuilds; a ``--data`` folder's settings are not recorded); run in a worker of the
    pool."""
    # lazy: pandas, pyarrow, scipy (importing this module does not load it)
    from emgdz.data import load_quesada

    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz.experiments.calibration import calibration_table, simulated_isometric

    mj = load_quesada(data, subjects=sids, protocol=["MJ"], raw=False, mvc=False)
    iso = simulated_isometric(mj.subjects) if own_cohort else []
    # lazy: pinocchio, numba (the sim layer; importing this module does not load it)
    from emgdz.sim.subject import load_able_config

    damping = load_able_config().viscous_mode_damping if own_cohort else None
    if not own_cohort:
        log.info("calibration: --data given; the isometric EMD protocol runs on emgdz's "
                 "own cohort only (the simulator settings of a data folder are not "
                 "recorded)")
    return calibration_table(mj.trials(), isometric=iso, damping=damping)


def _pool(cfg: EvalConfig):
    """One local process pool for every sweep of the run (``--executor process`` with
    more than one job: workers forked once, torch imported once); else nothing."""

    if cfg.executor == "process" and int(cfg.jobs) > 1:

        return process_pool(int(cfg.jobs))
    return contextlib.nullcontext()


def _experiment1(run: RunDir, data: Path, cfg: EvalConfig, kind: str, res: dict,
                 progress: bool) -> None:
    # lazy: pandas, pyarrow, scipy (importing this module does not load it)
    from emgdz.data.quesada import _subject_dirs

    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz.experiments.guarantee import run_guarantee, violations

    sids = [p.name for p in _subject_dirs(data)][: cfg.subjects]
    models = list(cfg.models) if kind != "sca" else ["4hnn"]
    # lazy: pandas, pyarrow, scipy (importing this module does not load it)
    from emgdz.data.schema import ENVELOPE_KINDS

    kinds = filled("envelopes", cfg.envelopes)
    for e in kinds:
        check_option("envelopes", e, list(ENVELOPE_KINDS))
    primary = kinds[0]
    envelopes = kinds if kind != "sca" else (primary,)
    # the input statistics of the random-tracking (training-protocol) trials beside their
    # sources: the simulated cohort's calibration, or the real data's own statistics. It
    # needs none of the sweep's results: in a pool it is queued behind the sweep's tasks
    # (the first worker the sweep leaves idle computes it), not run alone after them
    pool = _open_pool()
    calibration = []

    def queue_calibration(ex):
        if ex is pool:
            calibration.append(pool.submit(_calibration, data, sids, not cfg.data))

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
    specs = _experiment1_figures(run, df, test, hists, cfg, kind, models, sids, primary)
    run.figures(specs, executor=pool)
    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz.experiments.calibration import write_calibration_table

    table = (calibration[0].result() if calibration
             else _calibration(data, sids, not cfg.data))
    res["calibration"] = write_calibration_table(table, run)


def _experiment1_figures(run: RunDir, df, test, hists: dict, cfg: EvalConfig, kind: str,
                         models: list[str], sids: list[str], primary: str) -> list:
    """Experiment 1's figures as (name, draw, args, kwargs), to be drawn together."""
    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz.experiments.guarantee import ERROR_BINS, job_kind

    # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
    from emgdz.plots import paper as figs

    specs = []                              # (name, draw, args, kwargs), drawn together

    def figure(name, draw, *args, **kwargs):
        specs.append((name, draw, args, kwargs))

    if kind != "sca":
        figure("guarantee_a", figs.guarantee_a, test)
        figure("guarantee_b", figs.guarantee_b, test, paper_min=paper.P_MA_MIN)
        figure("error_distributions", figs.error_distributions,
               {"hists": hists, "bins": ERROR_BINS, "rows": test})
        figure("pci_per_model", figs.pci_per_model, test, paper.PCI)
        if (df.split != "test").any():
            figure("unseen_tasks", figs.unseen_tasks, df)
    figure("sca_vs_dza", figs.sca_vs_dza, test)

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
    return specs


def _other_envelope(cfg: EvalConfig) -> str | None:
    """Experiment 2's second envelope kind (the model trained on zero-phase envelopes in
    the same closed loop), or None."""
    kinds = filled("envelopes", cfg.envelopes)
    return kinds[1] if len(kinds) > 1 and kinds[1] != "causal" else None


def _experiment2_sweep(run: RunDir, cfg: EvalConfig, progress: bool = False):
    """Experiment 2's jobs (:func:`~emgdz.experiments.assistance.run_assistance`): with two
    envelope kinds, the same closed loop with a model trained on the other one
    (zero-phase), what the paper's offline bound says about the online error
    (experiment-2 tables only); both variants in one sweep."""
    # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
    from emgdz.experiments.assistance import run_assistance

    other = _other_envelope(cfg)
    return run_assistance(run.path,
                          n_subjects=filled("assist_subjects", cfg.assist_subjects),
                          seed=cfg.seed, cohort_seed=cfg.seed,
                          duration=filled("duration", cfg.duration),
                          tasks=cfg.assist_tasks, executor=cfg.executor,
                          n_jobs=cfg.jobs, address=cfg.address, progress=progress,
                          submitit=cfg.submitit_options(), human=cfg.human, body=cfg.body,
                          model_overrides=cfg.model_overrides,
                          also=[(other, ("dza", "da", "tr"))] if other else ())


def _experiment2(run: RunDir, cfg: EvalConfig, res: dict, progress: bool,
                 sweep: Callable | None = None) -> None:
    # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
    from emgdz.experiments.assistance import orderings

    # lazy: pandas, pyarrow, scipy, sklearn (importing this module does not load it)
    from emgdz.plots import paper as figs

    other = _other_envelope(cfg)
    out = sweep() if sweep is not None else _experiment2_sweep(run, cfg, progress)
    (df, thresholds), *rest = out if isinstance(out, list) else [out]   # a list with also
    res["assistance"] = df
    res["body"] = cfg.body                      # in metrics.json and the report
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

    run.figures([("assistance", figs.assistance_figure, (df,), {}),
                 ("online_vs_offline", gfigs.online_vs_offline, (df,), {})],
                executor=_open_pool())
    atomic_write_text(run.file("tables/thresholds.json"), json.dumps(thresholds, indent=1))


#: the registry (:mod:`emgdz.registry`) is re-exported: ``evaluate.EXPERIMENTS``
__all__ = ["ALL", "EXPERIMENTS", "KINDS", "EvalConfig", "Experiment", "default_cohort",
           "evaluate", "experiment", "report_sections", "report_title"]


def run_robustness(config: RobustnessConfig | None = None, out: str | Path = "runs",
                   progress: bool = False) -> Path:
    """Run the robustness study (:func:`emgdz.experiments.robustness.robustness_study`)
    in a run folder of its own with its report.

    Parameters
    ----------
    config : RobustnessConfig, optional
        The study's settings (default: ``RobustnessConfig()``).
    out : path
        Root of the run folders.
    progress : bool
        Show progress bars.

    Returns
    -------
    Path
        ``<out>/evaluate/robustness-...`` with the study's tables and figures,
        ``report.md`` / ``report.html`` and ``metrics.json``. Rerunning the same settings
        resumes finished jobs.
    """
    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz.experiments.robustness import RobustnessConfig, ranges_table, robustness_study

    # lazy: pandas, pyarrow (importing this module does not load it)
    from emgdz.report.writer import write_report

    config = RobustnessConfig() if config is None else config
    cfg = config.check()
    ranges_table()                                          # RANGES valid before any output
    check_output(out, expect="dir")
    t0 = time.perf_counter()
    run = RunDir.create(out, "evaluate", run_id=config.key(), config=asdict(cfg),
                        seed=cfg.seed)
    try:
        res = robustness_study(run, cfg, progress)
        res["seconds"] = round(time.perf_counter() - t0, 1)
        exp = experiment("robustness")
        write_report(run, res, exp.report_sections(), exp.title)
        summary = res["robustness"]["summary"]
        run.write_json("metrics.json", {
            "kind": "robustness", "seconds": res["seconds"], "config": asdict(cfg),
            **res["robustness"]["cost"],
            "orderings": summary.drop(columns=["label", "criterion"]).to_dict("records")})
        log.info("robustness study finished in %.1f s: %s", res["seconds"],
                 run.path / "report.md")
        run.finish()
    except BaseException as exc:
        run.fail(exc)                               # never a folder like an unfinished run
        raise
    finally:
        run.close()
    return run.path
