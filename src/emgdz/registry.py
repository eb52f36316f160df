"""The experiments of ``emgdz evaluate``, listed once (:data:`EXPERIMENTS`).

A module of its own that imports nothing heavy: the CLI builds one subcommand per entry
before it parses (``emgdz --help`` and an argument error answer without loading the
simulator, the sweep machinery or numpy-heavy modules); :mod:`emgdz.evaluate` runs them.
Every reference is a ``"module:attribute"`` string, resolved when the experiment runs.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from emgdz._core.validation import lookup

if TYPE_CHECKING:
    from emgdz.report.markdown import Section


@dataclass(frozen=True)
class Experiment:
    """One experiment of ``emgdz evaluate`` (an entry of :data:`EXPERIMENTS`).

    Attributes
    ----------
    name : str
        The subcommand (``emgdz evaluate NAME``) and the run folder's prefix.
    title : str
        What its report reproduces, for the heading.
    help : str
        The subcommand's help.
    run : str or None
        ``"module:function"`` of ``function(run, cfg, res, progress)``, which fills ``res``
        with the experiment's tables and writes them and its figures into ``run``; None for
        a study with a command of its own (``robustness``). Resolved when the experiment
        runs, so that listing the experiments imports nothing heavy (the CLI parses first).
    sections : tuple of str
        ``"module:attribute"`` of each :class:`~emgdz.report.markdown.Section` of its
        report, in order.
    checks_data : bool
        Whether ``--data`` is read (and so validated) before any output is written.
    sweep : str or None
        ``"module:function"`` of ``function(run, cfg)``: the experiment's jobs alone (its
        sweep; no tables, figures or report), returning what :attr:`run` needs of them.
        When a run has several experiments and one shared process pool, :func:`evaluate`
        starts it beside the earlier experiments' sweeps (:class:`~emgdz.experiments.
        sweep.Background`) and gives :attr:`run` ``sweep=`` a callable returning its
        result. None: the run function runs its jobs itself.
    """

    name: str
    title: str
    help: str
    run: str | None
    sections: tuple[str, ...]
    checks_data: bool = False
    sweep: str | None = None

    def run_function(self) -> Callable:
        """The resolved :attr:`run` function."""
        if self.run is None:
            raise ValueError(f"experiment {self.name!r} has a command of its own")
        return _resolve(self.run)

    def sweep_function(self) -> Callable | None:
        """The resolved :attr:`sweep` function (None without one)."""
        return _resolve(self.sweep) if self.sweep else None

    def report_sections(self) -> list[Section]:
        """The resolved :attr:`sections`."""
        return [_resolve(s) for s in self.sections]


def _resolve(ref: str):
    module, _, attr = ref.partition(":")
    return getattr(importlib.import_module(module), attr)


_EXP1 = ("emgdz.report.guarantee:SECTION", "emgdz.report.calibration:SECTION")

#: Every experiment, listed once, in report order. ``emgdz evaluate`` (``kind="all"``)
#: runs :data:`ALL`; adding an experiment is one entry here plus its module in
#: :mod:`emgdz.experiments` and its section in :mod:`emgdz.report`.
EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("guarantee", "experiment 1 (the guarantee)",
               "Experiment 1: L_test vs L_B*, P(M_a) with and without the dead-zone, PCI, "
               "error distributions, and the guarantee on unseen tasks.",
               "emgdz.evaluate:_run_guarantee", _EXP1, checks_data=True),
    Experiment("assistance", "experiment 2 (closed-loop assistance)",
               "Experiment 2: closed-loop DZA, DA, TR and SCA with the simulated human on "
               "PTT, LTT, RR and PP (ISJ, muscle activation).",
               "emgdz.evaluate:_experiment2", ("emgdz.report.assistance:SECTION",),
               sweep="emgdz.evaluate:_experiment2_sweep"),
    Experiment("sca", "SCA vs DZA offline", "SCA vs DZA offline (P(M_a) and PCI per subject).",
               "emgdz.evaluate:_run_sca", _EXP1, checks_data=True),
    Experiment("thresholds", "thresholds",
               "Beyond the paper: every dead-zone threshold rule (emgdz.bound.THRESHOLDS) at "
               "levels 0.80/0.89/0.95/0.99 (the risk-control rules at epsilon = 0.5 N·m) on "
               "seen and unseen tasks and under task shift (load added / removed): promise "
               "kept, P(M_a), the assistance given, PCI, T_dz.",
               "emgdz.evaluate:_run_thresholds", ("emgdz.report.thresholds:SECTION",
                                                  "emgdz.report.thresholds_shift:SECTION")),
    Experiment("validate", "validation of the simulated human",
               "The simulated human against published experiments (Lenzi 2012, Franklin "
               "2003 / Burdet 2001, Gribble 2003), with the frozen parameters experiment 2 "
               "uses.",
               "emgdz.experiments.validate:run_validate_experiment",
               ("emgdz.report.validate:SECTION",)),
    Experiment("robustness", "experiment 2 across plausible simulated humans",
               "Beyond the paper: experiment 2 on simulated humans drawn over literature "
               "ranges.", None, ("emgdz.report.robustness:SECTION",)),
)
#: What ``emgdz evaluate`` runs: the paper's two experiments.
ALL = ("guarantee", "assistance")
#: The ``kind`` values :func:`evaluate` accepts.
KINDS = ("all", *(e.name for e in EXPERIMENTS if e.run is not None))


def experiment(name: str) -> Experiment:
    """The entry of ``name`` in :data:`EXPERIMENTS`.

    Parameters
    ----------
    name : str
        The experiment's name (its subcommand).

    Returns
    -------
    Experiment

    Raises
    ------
    ValueError
        For an unknown name, with the valid ones.
    """
    return lookup({e.name: e for e in EXPERIMENTS}, name, "experiment")


def report_title(kind: str) -> str:
    """What a run of ``kind`` reproduces, for its report's heading.

    Parameters
    ----------
    kind : str
        ``"all"`` or an experiment's name.

    Returns
    -------
    str
    """
    return "both experiments" if kind == "all" else experiment(kind).title


def _experiments(kind: str) -> list[Experiment]:
    return [experiment(k) for k in (ALL if kind == "all" else (kind,))]


def report_sections(kind: str) -> list[Section]:
    """The report sections of a run of ``kind``, in order, each once.

    Parameters
    ----------
    kind : str
        ``"all"`` or an experiment's name.

    Returns
    -------
    list of Section
    """
    return list(dict.fromkeys(s for e in _experiments(kind) for s in e.report_sections()))


__all__ = ["ALL", "EXPERIMENTS", "KINDS", "Experiment", "experiment", "report_sections",
           "report_title"]
