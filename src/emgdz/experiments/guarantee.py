"""Experiment 1: the general performance guarantee (paper Sec. III-A, Fig. guarantee).

Every (subject, model) is run once per envelope kind (job kind ``guarantee-causal`` and
``guarantee-zero-phase``): causal features are what the closed loop runs, zero-phase the
paper's offline processing, so the cost of causality is measured on the same data.

Per subject and model: train on the first 3 random-tracking trials, retrain the heads under
the bound (L_B*, per joint), set T_dz = 2 L_B*, and evaluate on the other 7 trials:
L_test vs L_B* (Proposition 1), P(M_a) without (DA) and with the dead-zone (DZA) against
P_B* = 0.89 (Theorem 1), PCI, SCA, and the error distribution. When the dataset has
test-task trials (PTT, LTT, RR, PP), the same is reported on each of them ("the guarantee
on unseen tasks").
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from emgdz.experiments.sweep import Job, Shared, run_jobs
from emgdz.models.config import config_file

log = logging.getLogger("emgdz")

#: Histogram bins of the error-distribution figure (N·m).
ERROR_BINS = np.linspace(-15, 15, 121)


def read_subject(root: str | Path, subject: str, *, raw: bool, mvc: bool | None = None):
    """One subject of the dataset at ``root`` as the sweeps read it: MJ and the test-task
    protocols present; raw EMG and MVC recordings only when ``raw`` (``mvc``: default
    ``raw``).

    Parameters
    ----------
    root : path-like
        The dataset folder (public layout, one folder per subject).
    subject : str
        Subject id (its folder's name).
    raw : bool
        Read the raw EMG (``emgRaw.csv``).
    mvc : bool, optional
        Read the MVC recordings (default: as ``raw``).

    Returns
    -------
    Subject
    """
    from emgdz.data import load_quesada  # lazy: scipy (importing this module does not load it)
    from emgdz.sim.tasks import TEST_TASKS  # lazy: scipy (importing this module does not load it)

    sdir = Path(root) / subject
    protocols = ["MJ"] + [t.upper() for t in TEST_TASKS if (sdir / t.upper()).is_dir()]
    ds = load_quesada(root, subjects=[subject], protocol=protocols, raw=raw,
                      mvc=raw if mvc is None else mvc, verbose=False)
    return ds.subject(subject)


def read_only(subject):
    """Make every array of a :class:`~emgdz.data.Subject` read-only, in place, and return
    it: data shared by several jobs cannot be changed by one of them (a write raises).

    Parameters
    ----------
    subject : Subject
        The subject: its MVC recordings' raw EMG and every trial's arrays (EMG, q, dq, τ,
        time, raw and causal EMG, extras).

    Returns
    -------
    Subject
        ``subject`` itself.
    """
    arrays = [r.emg_raw for r in subject.mvc]
    for tr in subject.trials:
        arrays += [tr.emg, tr.q, tr.dq, tr.tau, tr.time, tr.emg_raw, tr.emg_causal,
                   *tr.extra.values()]
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return subject


def by_subject(job: Job) -> str:
    """The read-once group of a job: its subject (:class:`~emgdz.experiments.sweep.Shared`).

    Parameters
    ----------
    job : Job

    Returns
    -------
    str
        ``job.subject``.
    """
    return job.subject


def _one_subject(jobs) -> str:
    subjects = sorted({j.subject for j in jobs})
    if len(subjects) != 1:
        raise ValueError(f"jobs sharing one read must have one subject, got {subjects}")
    return subjects[0]


def guarantee_data(jobs, context: dict):
    """The subject the given guarantee jobs (one subject, any envelope kinds) read, read
    once: with raw EMG and MVC recordings when one of them trains on causal envelopes
    (what each of those reads alone; the zero-phase ones use ``emg`` only), read-only.

    Parameters
    ----------
    jobs : sequence of Job
        Guarantee jobs of one subject.
    context : dict
        The sweep's context (``context["data"]``: the dataset folder).

    Returns
    -------
    Subject
        Read-only (:func:`read_only`).

    Raises
    ------
    ValueError
        When the jobs are of several subjects, or a job's kind is not a guarantee kind.
    """
    raw = any(envelope_of(j) == "causal" for j in jobs)
    return read_only(read_subject(context["data"], _one_subject(jobs), raw=raw))


def guarantee_job(job: Job, context: dict, shared=None) -> dict:
    """One (subject, model, seed): train, bound, evaluate. Returns rows + error histograms.

    ``shared``: the subject as :func:`guarantee_data` read it for this job's group (None:
    read it here).

    Parameters
    ----------
    job : Job
        Kind :func:`job_kind` of the envelope kind to train on, the subject, model family
        and seed.
    context : dict
        ``data`` (the dataset folder), and optionally ``n_train`` (random-tracking trials
        that train, default 3), ``threads`` (torch threads, default 1) and
        ``model_overrides`` (per family, fields of its ``ModelConfig``).
    shared : Subject, optional
        See above.

    Returns
    -------
    dict
        ``rows`` (:func:`~emgdz.experiments.offline.joint_rows` on the held-out
        random-tracking trials, split ``test``, and on each other task, split the task,
        with ``subject``, ``model``, ``seed``, ``envelope``, ``train_seconds`` and
        ``epochs``), ``error_hist`` (per joint, counts over :data:`ERROR_BINS`), ``t_dz``
        (per joint, N·m) and ``arrays`` (every 5th τ_h and τ̂_h of the test trials, and the
        error ACF per joint up to 2 s).

    Raises
    ------
    ValueError
        When ``shared`` is another subject's, the subject has no more random-tracking
        trials than ``n_train``, or the job's kind is not a guarantee kind.
    """
    import torch  # lazy: torch, tqdm (importing this module does not load it)

    # lazy: scipy, sklearn (importing this module does not load it)
    from emgdz.experiments.offline import joint_rows

    # lazy: scipy, sklearn, torch, tqdm (importing this module does not load it)
    from emgdz.models import model_config, train_model

    torch.set_num_threads(int(context.get("threads", 1)))
    envelope = envelope_of(job)
    root = context["data"]
    n_train = int(context.get("n_train", 3))
    overrides = context.get("model_overrides", {}).get(job.model, {})
    # causal envelopes come from emgCausal.csv or, where it is absent (the public data),
    # from emgRaw.csv and the MVC recordings; zero-phase ones need neither
    subj = shared if shared is not None else read_subject(root, job.subject,
                                                          raw=envelope == "causal")
    if subj.id != job.subject:
        raise ValueError(f"job {job.key} was given subject {subj.id}'s data")
    mj = subj.select(tasks="random_tracking")
    if len(mj) <= n_train:
        raise ValueError(f"subject {job.subject} has {len(mj)} random-tracking trials; "
                         f"need more than {n_train}")
    model = train_model(mj[:n_train], model=model_config(job.model, **overrides),
                        random_state=job.seed, envelope=envelope)
    # lazy: scipy, sklearn (importing this module does not load it)
    from emgdz.bound.diagnostics import acf

    # lazy: scipy, sklearn (importing this module does not load it)
    from emgdz.experiments.offline import predictions

    pred, tau, counts = predicted = predictions(model, mj[n_train:], counts=True)
    rows, errors = joint_rows(model, mj[n_train:], split="test", predicted=predicted)
    hist = {j: np.histogram(errors[:, i], ERROR_BINS)[0].tolist()
            for i, j in enumerate(model.joints)}
    pairs = {"tau_h": tau[::5], "tau_hat": pred[::5]}     # for the illustration figure
    for i, j in enumerate(model.joints):                  # for the diagnostics figure
        pairs[f"acf/{j}"] = acf(tau[:, i] - pred[:, i], segments=counts,
                                max_lag=int(2 * model.fs))
    for task in [t for t in subj.tasks if t != "random_tracking"]:
        trials = subj.select(tasks=task)
        task_rows, _ = joint_rows(model, trials, split=task)
        rows += task_rows
    for r in rows:
        r.update(subject=job.subject, model=job.model, seed=job.seed, envelope=envelope,
                 train_seconds=model.info["train_seconds"], epochs=model.info["epochs"])
    return {"rows": rows, "error_hist": hist, "t_dz": model.t_dz.tolist(), "arrays": pairs}


JOB_KIND = "guarantee"


def job_kind(envelope: str) -> str:
    """The sweep job kind of experiment 1 for an envelope kind.

    Parameters
    ----------
    envelope : str
        ``"causal"`` or ``"zero-phase"``.

    Returns
    -------
    str
        ``"guarantee-<envelope>"``.
    """
    return f"{JOB_KIND}-{envelope}"


def envelope_of(job: Job) -> str:
    """The envelope kind a guarantee job trains on (the inverse of :func:`job_kind`).

    Parameters
    ----------
    job : Job

    Returns
    -------
    str
        A name of :data:`emgdz.data.schema.ENVELOPE_KINDS`.

    Raises
    ------
    ValueError
        When ``job.kind`` is not ``guarantee-<envelope kind>``.
    """
    # lazy: scipy (importing this module does not load it)
    from emgdz.data.schema import ENVELOPE_KINDS

    kind = job.kind[len(JOB_KIND) + 1:]
    if not job.kind.startswith(JOB_KIND + "-") or kind not in ENVELOPE_KINDS:
        raise ValueError(f"job kind {job.kind!r} is not one of "
                         f"{[job_kind(k) for k in ENVELOPE_KINDS]}")
    return kind


def guarantee_inputs(job: Job, context: dict) -> list[Path]:
    """The files a guarantee job reads: its subject's folder (all protocols, MVC, json)
    and its family's packaged model config (:func:`emgdz.models.config.config_file`).

    Parameters
    ----------
    job : Job
    context : dict
        The sweep's context (``context["data"]``: the dataset folder).

    Returns
    -------
    list of pathlib.Path
    """
    return [Path(context["data"]) / job.subject, config_file(job.model)]


def run_guarantee(data: str | Path, out: str | Path, *, models, subjects=None,
                  n_train: int = 3, seed: int = 0, executor: str = "process",
                  n_jobs: int = 2, address: str | None = None, progress: bool = False,
                  model_overrides: dict | None = None,
                  envelopes=("causal",), submitit=None, then=None
                  ) -> tuple[pd.DataFrame, dict]:
    """Run experiment 1 as a resumable sweep; return (rows table, error histograms).

    ``envelopes``: the envelope kinds to train on (one job per subject × model × kind);
    rows carry an ``envelope`` column and histograms are keyed (subject, model, kind).
    ``executor``, ``n_jobs``, ``address``, ``submitit``, ``then``: as for
    :func:`~emgdz.experiments.sweep.run_jobs`.

    Parameters
    ----------
    data : path-like
        The dataset folder (public layout).
    out : path-like
        The sweep's root (job folders under ``<out>/jobs/``).
    models : sequence of str
        Model families.
    subjects : sequence of str, optional
        Subject ids (default: every subject folder of ``data``).
    n_train : int
        Random-tracking trials that train (default 3); the others test.
    seed : int
        Every job's seed (default 0).
    executor, n_jobs, address, submitit, then :
        See above.
    progress : bool
        Show a progress bar.
    model_overrides : dict, optional
        Per family, fields of its ``ModelConfig``.
    envelopes : sequence of str
        See above (default causal only).

    Returns
    -------
    rows : pandas.DataFrame
        The ``rows`` of every :func:`guarantee_job`.
    hists : dict
        ``(subject, model, envelope) ->`` per joint, the error histogram counts over
        :data:`ERROR_BINS`.
    """
    # lazy: scipy (importing this module does not load it)
    from emgdz.data.quesada import _subject_dirs

    data = Path(data)
    sids = subjects or [p.name for p in _subject_dirs(data)]
    jobs = [Job(job_kind(e), s, m, seed) for e in envelopes for s in sids for m in models]
    ctx = {"data": str(data), "n_train": n_train, "threads": 1,
           "model_overrides": model_overrides or {}}
    results = run_jobs(guarantee_job, jobs, out, context=ctx, executor=executor,
                       n_jobs=n_jobs, address=address, progress=progress,
                       inputs=guarantee_inputs, location_keys=("data",),
                       submitit=submitit, shared=Shared(by_subject, guarantee_data),
                       then=then)
    rows = [r for res in results for r in res["rows"]]
    hists = {(res["job"]["subject"], res["job"]["model"],
              envelope_of(Job(**res["job"]))): res["error_hist"] for res in results}
    return pd.DataFrame(rows), hists


def violations(df: pd.DataFrame) -> pd.DataFrame:
    """Counts of L_test > L_B* and of P(M_a) < P_B* (with the dead-zone), per split/model/joint.

    Parameters
    ----------
    df : pandas.DataFrame
        The rows of :func:`run_guarantee` (``split``, ``model``, ``joint``, ``subject``,
        ``bound_holds``, ``guarantee_holds``, ``p_ma_dza``, ``p_ma_da``).

    Returns
    -------
    pandas.DataFrame
        Per split, model and joint: ``n``, ``l_test_gt_l_b``, ``p_ma_lt_bound``,
        ``min_p_ma_dza`` and ``mean_gain`` (mean P(M_a) with minus without the dead-zone).
    """
    g = df.groupby(["split", "model", "joint"], sort=False)
    return g.agg(n=("subject", "size"),
                 l_test_gt_l_b=("bound_holds", lambda s: int((~s).sum())),
                 p_ma_lt_bound=("guarantee_holds", lambda s: int((~s).sum())),
                 min_p_ma_dza=("p_ma_dza", "min"),
                 mean_gain=("p_ma_dza", "mean")).reset_index().assign(
        mean_gain=lambda d: d["mean_gain"] - g["p_ma_da"].mean().to_numpy())
