"""Training: stage 1 (any training: Adam + MSE, early stopping on a held-out trial; skipped
when h has no parameters, as MVLR's, since stage 2 refits the head from zero), then stage 2
(freeze h, retrain each joint's head with :class:`emgdz.bound.BoundedLinearHead`).
"""

from __future__ import annotations

import copy
import json
import logging
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import torch
from tqdm import tqdm

from emgdz._core.io import atomic_write_bytes, write_json
from emgdz._core.io import jsonable as _jsonable
from emgdz._core.validation import check_option, lookup
from emgdz.bound import BoundedLinearHead, ZeroHeadWarning, l_b
from emgdz.bound.diagnostics import error_diagnostics
from emgdz.bound.retrain import zero_head_message
from emgdz.bound.thresholds import Threshold, ThresholdSpec, loss_ess_per_trial
from emgdz.data.quesada import protocol_folder
from emgdz.data.schema import ENVELOPE_KINDS
from emgdz.models.adam import Adam
from emgdz.models.checkpoint import (
    _CORE_KEY,
    FORMAT,
    CheckpointError,
    core_of,
    read_checkpoint,
    sha256_bytes,
)
from emgdz.models.config import ModelConfig, model_config
from emgdz.models.delay import resolve_delay
from emgdz.models.export import export_numpy
from emgdz.models.families import FAMILIES
from emgdz.models.nets import TorqueModel, build_net
from emgdz.models.windows import lag_samples, make_inputs, stack_trials

if TYPE_CHECKING:
    from emgdz.bound.retrain import BoundTrace
    from emgdz.bound.thresholds import Threshold

log = logging.getLogger("emgdz")


@dataclass
class JointBound:
    """Stage-2 result for one joint (Eq. LB): coefficients and the bound's constants."""

    coef: np.ndarray
    l_b_star: float
    k_star: int
    C: float
    R: float
    delta: float
    lr: float
    n: int
    train_mae: float
    trace: BoundTrace | None = field(default=None, repr=False)
    R_rule: str = "max-abs-y"
    #: premise diagnostics of the training residuals (:mod:`emgdz.bound.diagnostics`)
    diagnostics: dict | None = field(default=None, repr=False)
    #: Eq. (LB) at k* with the effective sample size n_eff in place of n
    l_b_star_n_eff: float | None = None
    #: Per training trial: samples, MAE at k* (N·m) and the effective size of the losses
    #: |v_i(k*)| (Geyer) -- what the dependence-aware rules of :mod:`emgdz.bound` need.
    train_trial_sizes: list | None = None
    train_trial_mae: list | None = None
    train_trial_loss_ess: list | None = None

    @property
    def t_dz(self) -> float:
        """The paper's threshold T_dz = 2 L_B* (Remark 1)."""
        return 2.0 * self.l_b_star


class TrainedModel:
    """A trained EMG-to-torque model with bounded heads, usable without torch at inference
    (:meth:`predict` runs a numpy export of the frozen network)."""

    def __init__(self, config: ModelConfig, net: TorqueModel, muscles, joints, fs: float,
                 x_mean, x_std, bounds: list[JointBound], info: dict | None = None,
                 envelope: str = "zero-phase"):
        self.config = config
        self.envelope = envelope
        self.net = net.eval()
        for p in self.net.parameters():
            p.requires_grad_(False)
        self.muscles = tuple(muscles)
        self.joints = tuple(joints)
        self.fs = float(fs)
        self.x_mean = np.asarray(x_mean, dtype=float)
        self.x_std = np.asarray(x_std, dtype=float)
        self.bounds = bounds
        self.info = info or {}
        self.delay = lag_samples(config.delay, fs)
        self.window = lag_samples(config.window, fs) if config.sequence else 1
        self._numpy = None
        #: The chosen dead-zone thresholds (:class:`emgdz.bound.Threshold`); ``None`` is
        #: the paper's rule, T_dz = 2 L_B* (Remark 1).
        self.threshold: Threshold | None = None

    # --- inference -----------------------------------------------------------------------
    @property
    def coef(self) -> np.ndarray:
        """Head coefficients of shape (m, n_joints)."""
        return np.column_stack([b.coef for b in self.bounds])

    @property
    def l_b_star(self) -> np.ndarray:
        return np.array([b.l_b_star for b in self.bounds])

    @property
    def t_dz(self) -> np.ndarray:
        """T_dz per joint (N·m): the chosen rule's, or the paper's 2 L_B*."""
        if self.threshold is not None:
            return np.asarray(self.threshold.t_dz, dtype=float)
        return 2.0 * self.l_b_star

    @property
    def threshold_info(self) -> Threshold:
        """The threshold record (rule, level, promise, assumptions, T_dz per joint)."""
        if self.threshold is not None:
            return self.threshold
        return ThresholdSpec().choose(self.bounds)

    def calibrated_threshold(self, spec: ThresholdSpec, calibration_trials=(),
                             shift_trials=()) -> Threshold:
        """The threshold ``spec`` gives this model, calibrated (rules that need it) on
        ``calibration_trials``; the model is left as it is.

        Parameters
        ----------
        spec : ThresholdSpec
            The rule, level and beta (validated where the spec was built).
        calibration_trials : sequence of Trial
            Held-out trials (none of them a training trial; ignored by rules that do not
            calibrate).
        shift_trials : sequence of Trial
            An unlabelled recording of the new task for rules with ``needs_shift`` (only
            their envelopes are read, never their torque); the features both sides are the
            model's envelopes at each estimated sample (:meth:`shift_features`).

        Returns
        -------
        Threshold
        """
        trials = list(calibration_trials) if spec.rule.needs_calibration else []
        train_names = set(self.info.get("train_trials", ()))
        used = sorted(t.name for t in trials
                      if t.task == "random_tracking" and t.name in train_names)
        if used:
            raise ValueError(f"calibration trial(s) {used} also trained the model; "
                             "calibration trials must be held out")
        pairs = [self.predict(t, pad=False) for t in trials]
        hats = [p for p, _ in pairs]
        errs = [t.tau[f:] - p for t, (p, f) in zip(trials, pairs, strict=True)]
        feats = shift = None
        if spec.rule.needs_shift:
            feats = [self.shift_features(t)[f:] for t, (_, f) in zip(trials, pairs,
                                                                    strict=True)]
            shift = (np.vstack([self.shift_features(t) for t in shift_trials])
                     if len(shift_trials) else None)
        return spec.choose(self.bounds, calibration_errors=errs or None,
                           calibration_tau_hat=hats or None,
                           calibration_names=[_trial_id(t) for t in trials],
                           calibration_features=feats, shift_features=shift)

    def shift_features(self, trial) -> np.ndarray:
        """The features the shift-aware threshold rule compares across tasks: the model's
        envelopes of ``trial`` in its channel order (no torque read).

        Parameters
        ----------
        trial : Trial
            A trial with the model's muscles and envelope kind.

        Returns
        -------
        ndarray of shape (n_samples, n_muscles)
        """
        self.check_compatible(trial)
        return np.asarray(trial.select_muscles(self.muscles, self.envelope), dtype=float)

    def set_threshold(self, rule: str | ThresholdSpec = "paper", level: float | None = None,
                      *, calibration_trials=(), beta: float | None = None,
                      shift_trials=()) -> Threshold:
        """Choose T_dz by ``rule`` (:data:`emgdz.bound.THRESHOLDS`) at ``level``; rules
        that need it calibrate on ``calibration_trials`` (held out from training). Only the
        threshold changes. ``rule="paper"`` with ``level=None`` restores the default.

        Parameters
        ----------
        rule : str or ThresholdSpec
            A rule name (with ``level`` and ``beta``, as :class:`~emgdz.bound.ThresholdSpec`)
            or a spec (then ``level`` and ``beta`` stay None).
        level, beta : float, optional
            The promised level and the trial-level miss probability.
        calibration_trials : sequence of Trial
            Held-out trials for the rules that calibrate.
        shift_trials : sequence of Trial
            The unlabelled recording of the new task (rules with ``needs_shift``).

        Returns
        -------
        Threshold
        """
        if isinstance(rule, ThresholdSpec):
            if level is not None or beta is not None:
                raise TypeError("set_threshold: give level and beta in the ThresholdSpec")
            spec = rule
        else:
            spec = ThresholdSpec(rule, level, beta)
        th = self.calibrated_threshold(spec, calibration_trials, shift_trials)
        self.threshold = None if spec.is_default else th
        log.info("threshold rule %s at level %.4g: T_dz = %s N·m", th.rule, th.level,
                 np.round(th.t_dz, 3).tolist())
        return th

    def features(self, X: np.ndarray) -> np.ndarray:
        """Frozen features h(x) of shape (n, m) for raw model inputs X (normalised here
        with the training mean and std).

        Parameters
        ----------
        X : array of shape (n, n_muscles) or (n, window, n_muscles)
            Raw model inputs (:func:`~emgdz.models.windows.make_inputs`), MVC-normalised
            envelopes; computed in float32, in batches of 8192.

        Returns
        -------
        ndarray of shape (n, m)
            The features (float64), the last column the constant 1.
        """
        Xn = (np.asarray(X, dtype=np.float32) - self.x_mean.astype(np.float32)) / \
            self.x_std.astype(np.float32)
        out = []
        with torch.no_grad():
            for i in range(0, Xn.shape[0], 8192):
                out.append(self.net.features(torch.from_numpy(np.ascontiguousarray(
                    Xn[i:i + 8192]))).double().numpy())
        # n_features: the feature module's int (nn.Module.__getattr__ types it Tensor | Module)
        return np.concatenate(out) if out else np.empty(
            (0, self.net.features.n_features))  # type: ignore[type-var]

    def predict_emg(self, emg: np.ndarray, *, pad: bool = True) -> tuple[np.ndarray, int]:
        """τ̂_h of shape (n, n_joints) for envelopes of shape (n_samples, n_muscles) in the
        model's channel order; returns (τ̂, first sample index).

        Parameters
        ----------
        emg : array of shape (n_samples, n_muscles)
            Envelopes (MVC-normalised) at the model's rate, columns in ``muscles`` order.
        pad : bool
            Edge-pad the start so every sample gets an estimate (``first = 0``); otherwise
            estimates start where the model's history is complete.

        Returns
        -------
        tau_hat : ndarray of shape (n, n_joints)
            τ̂_h (N·m) of samples ``first .. n_samples − 1``.
        first : int
            Index of the first estimated sample.

        Raises
        ------
        ValueError
            Without ``pad``, a record shorter than the model's history.
        """
        X, first = make_inputs(emg, delay=self.delay, window=self.window,
                               sequence=self.config.sequence, pad=pad)
        return self.features(X) @ self.coef, first

    def predict(self, trial, *, pad: bool = True) -> tuple[np.ndarray, int]:
        """τ̂_h for a :class:`~emgdz.data.Trial`; checks channel names and sampling rate.

        Parameters
        ----------
        trial : Trial
            A trial with the model's muscles, joints and rate (its envelopes of the
            model's ``envelope`` kind are used).
        pad : bool
            As :meth:`predict_emg`.

        Returns
        -------
        tau_hat : ndarray of shape (n, n_joints)
            τ̂_h (N·m).
        first : int
            Index of the first estimated sample of the trial.

        Raises
        ------
        ValueError
            The trial does not match the model (:meth:`check_compatible`), lacks the
            envelope kind, or is too short (without ``pad``).
        """
        self.check_compatible(trial)
        return self.predict_emg(trial.select_muscles(self.muscles, self.envelope), pad=pad)

    def check_compatible(self, trial) -> None:
        """Refuse a trial whose muscles, sampling rate or joints are not the model's.

        Parameters
        ----------
        trial : Trial
            Must hold every model muscle (any order, extra ones allowed), the model's rate
            ``fs`` (to 1e-9 Hz) and the same joints in the same order.

        Raises
        ------
        ValueError
            Naming every mismatch.
        """
        problems = []
        if set(self.muscles) - set(trial.muscles):
            problems.append(f"muscles: expected {list(self.muscles)}, actual "
                            f"{list(trial.muscles)}")
        if abs(trial.fs - self.fs) > 1e-9:
            problems.append(f"sampling rate: expected {self.fs} Hz, actual {trial.fs} Hz")
        if tuple(trial.joints) != self.joints:
            problems.append(f"joints: expected {list(self.joints)}, actual "
                            f"{list(trial.joints)}")
        if problems:
            raise ValueError(f"trial {trial.subject}/{trial.name} does not match the model: "
                             + "; ".join(problems))

    def numpy_predictor(self):
        """A torch-free predictor (numpy weights) for the real-time loop."""

        if self._numpy is None:
            self._numpy = export_numpy(self)
        return self._numpy

    # --- persistence ---------------------------------------------------------------------
    def save(self, folder: str | Path) -> Path:
        """Write ``model.safetensors`` (weights + retrained heads) and ``model.json``
        (schema ``emgdz-model/2``, :mod:`emgdz.models.checkpoint`), the weights first.

        Parameters
        ----------
        folder : str or Path
            The run folder (created); both files are replaced atomically.

        Returns
        -------
        Path
            ``folder``.
        """
        # lazy: safetensors (importing this module does not load it)
        from safetensors.torch import save

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        tensors = {f"net.{k}": v.detach().cpu().contiguous()
                   for k, v in self.net.state_dict().items()}
        tensors["bound.coef"] = torch.from_numpy(np.ascontiguousarray(self.coef, dtype=float))
        tensors["input.mean"] = torch.from_numpy(self.x_mean.astype(float).copy())
        tensors["input.std"] = torch.from_numpy(self.x_std.astype(float).copy())
        meta = _jsonable({
            "format": FORMAT, "config": asdict(self.config),
            "envelope": self.envelope,
            "muscles": list(self.muscles), "joints": list(self.joints), "fs": self.fs,
            "delay_samples": self.delay, "window_samples": self.window,
            "normalisation": {"mean": self.x_mean.tolist(), "std": self.x_std.tolist()},
            "n_features": int(self.coef.shape[0]),
            "bounds": [{k: v for k, v in asdict(b).items() if k not in ("coef", "trace")}
                       | {"t_dz": float(t)} for b, t in zip(self.bounds, self.t_dz,
                                                           strict=True)],
            "threshold": self.threshold_info.to_dict(),
            "info": self.info,
        })
        core = json.dumps(core_of(meta), sort_keys=True)
        blob = save(tensors, metadata={_CORE_KEY: core})
        meta["weights_sha256"] = sha256_bytes(blob)
        atomic_write_bytes(folder / "model.safetensors", blob)
        write_json(folder / "model.json", meta)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> TrainedModel:
        """Load a checkpoint written by :meth:`save` (safetensors + JSON; never pickle).

        Everything is validated before any tensor is allocated
        (:func:`emgdz.models.checkpoint.read_checkpoint`); a bad checkpoint raises
        :class:`~emgdz.models.checkpoint.CheckpointError` naming the file and the field.

        Parameters
        ----------
        folder : str or Path
            A run folder holding ``model.json`` and ``model.safetensors``.

        Returns
        -------
        TrainedModel
            With the saved threshold rule (the paper's when it saved ``2 L_B*``).

        Raises
        ------
        CheckpointError
            The checkpoint is invalid (also a threshold with a wrong number of values).
        """

        meta, cfg, tensors = read_checkpoint(folder)
        net = build_net(cfg, len(meta["muscles"]), len(meta["joints"]))
        state = {k[4:]: v for k, v in tensors.items() if k.startswith("net.")}
        try:
            net.load_state_dict(state)
        except RuntimeError as exc:  # pragma: no cover - shapes were checked above
            raise CheckpointError(Path(folder) / "model.safetensors", "net",
                                  str(exc).splitlines()[0]) from None
        coef = tensors["bound.coef"].numpy()
        bounds = [JointBound(coef=coef[:, j].astype(float), **{k: b[k] for k in (
            "l_b_star", "k_star", "C", "R", "delta", "lr", "n", "train_mae")},
                             **{k: b[k] for k in ("R_rule", "diagnostics", "l_b_star_n_eff")
                                if k in b},
                             **{k: b.get(k) for k in ("train_trial_sizes", "train_trial_mae",
                                                      "train_trial_loss_ess")})
                  for j, b in enumerate(meta["bounds"])]
        model = cls(cfg, net, meta["muscles"], meta["joints"], meta["fs"],
                    tensors["input.mean"].numpy(), tensors["input.std"].numpy(), bounds,
                    meta.get("info", {}), envelope=meta.get("envelope", "zero-phase"))
        th = meta.get("threshold")
        if th and not (th.get("rule") == "paper" and th.get("t_dz") == [
                float(v) for v in 2.0 * model.l_b_star]):
            model.threshold = Threshold.from_dict(th)
            if len(model.threshold.t_dz) != len(model.joints):
                raise CheckpointError(Path(folder) / "model.json", "threshold.t_dz",
                                      f"has {len(model.threshold.t_dz)} values for "
                                      f"{len(model.joints)} joints")
        return model


def _trial_id(trial) -> str:
    if trial.task == "random_tracking":
        return trial.name
    return f"{protocol_folder(trial.task)}/{trial.name}"


def _trial_summary(residuals) -> dict:
    """Per-trial sizes, MAE and loss effective sizes of training residuals v_i(k*)."""
    ok = all(r.size >= 4 for r in residuals)
    return {"train_trial_sizes": [int(r.size) for r in residuals],
            "train_trial_mae": [float(np.abs(r).mean()) for r in residuals],
            "train_trial_loss_ess": loss_ess_per_trial(residuals) if ok else None}


def train_model(trials: Sequence, *, model: str | ModelConfig = "4hnn",
                muscles: Sequence[str] | None = None, random_state: int = 0,
                n_threads: int | None = None, progress: bool = False,
                val_trials: int = 1, envelope: str = "causal") -> TrainedModel:
    """Stage 1 + stage 2 on training trials of one subject.

    Parameters
    ----------
    trials : sequence of Trial
        Training trials (e.g. the first 3 random-tracking trials). The last ``val_trials``
        of them are the stage-1 validation split; stage 2 (the bound) uses all of them.
    model : str or ModelConfig
        Family name or a full config.
    random_state : int
        Seeds weight initialisation and batch order (deterministic on CPU).
    n_threads : int, optional
        torch intra-op threads for this call.
    progress : bool
        Show a tqdm bar over epochs (stderr).
    envelope : {"causal", "zero-phase"}
        The envelopes the model is trained on, and so the ones its bound covers.
        ``"causal"`` (default) are the features the real-time pipeline computes; a model
        for the closed loop must use them. ``"zero-phase"`` is the paper's offline
        processing (``emgFilt.csv``). The delay follows from the kind
        (:func:`emgdz.models.delay.resolve_delay`).
    """

    check_option("envelope", envelope, list(ENVELOPE_KINDS))
    cfg = model if isinstance(model, ModelConfig) else model_config(model)
    trials = list(trials)
    if not trials:
        raise ValueError("at least one training trial is needed")
    muscles = tuple(muscles or trials[0].muscles)
    fs = trials[0].fs
    for tr in trials:
        if abs(tr.fs - fs) > 1e-9:
            raise ValueError(f"trial {tr.name} has fs {tr.fs} Hz, expected {fs} Hz")
        tr.envelopes(envelope)          # a clear error when a trial lacks this kind
    delay_s, delay_info = resolve_delay(cfg, envelope, trials, muscles, fs)
    cfg = replace(cfg, delay=delay_s)
    if cfg.causal_delay != "auto":              # a number given as text (--set, YAML)
        cfg = replace(cfg, causal_delay=float(cfg.causal_delay))
    delay = lag_samples(cfg.delay, fs)
    window = lag_samples(cfg.window, fs) if cfg.sequence else 1
    t0 = time.perf_counter()
    X, Y, counts = stack_trials(trials, muscles, delay=delay, window=window,
                                sequence=cfg.sequence, kind=envelope)
    n_val = sum(counts[-val_trials:]) if len(trials) > val_trials else 0
    trained = fit_arrays(X, Y, model=cfg, muscles=muscles, joints=trials[0].joints, fs=fs,
                         n_val=n_val, random_state=random_state, n_threads=n_threads,
                         progress=progress, envelope=envelope, counts=counts)
    trained.info = {"train_trials": [t.name for t in trials], **trained.info,
                  "envelope": envelope, "delay": delay_info,
                  "train_seconds": round(time.perf_counter() - t0, 3),
                  "subject": trials[0].subject}
    log.debug("trained %s on %s (%d samples, %d epochs) in %.1f s: L_B* = %s N·m",
              cfg.family, ",".join(t.name for t in trials), X.shape[0],
              trained.info["epochs"], time.perf_counter() - t0,
              np.round(trained.l_b_star, 3).tolist())
    return trained


def fit_arrays(X: np.ndarray, Y: np.ndarray, *, model: ModelConfig, muscles: Sequence[str],
               joints: Sequence[str], fs: float, n_val: int = 0, random_state: int = 0,
               n_threads: int | None = None, progress: bool = False,
               envelope: str = "causal", counts: Sequence[int] | None = None
               ) -> TrainedModel:
    """Stage 1 + stage 2 on ready model inputs (what :func:`train_model` does after
    building them from trials).

    Parameters
    ----------
    X : ndarray of shape (n, n_muscles) or (n, window, n_muscles)
        Model inputs (delayed envelopes, or windows of them for sequence models).
    Y : ndarray of shape (n, n_joints)
        Torque targets (N·m).
    model : ModelConfig
    muscles, joints : sequence of str
        Channel and joint names (n_muscles and n_joints of them).
    fs : float
        Envelope rate (Hz), recorded in the model.
    n_val : int
        The last ``n_val`` rows are stage-1's validation split (0: validate on the
        training rows); stage 2 (the bound) uses every row.
    envelope : {"causal", "zero-phase"}
        The kind of envelopes X was built from (recorded in the model).
    counts : sequence of int, optional
        Rows per training trial, in order (the residual diagnostics never correlate across
        trials); default: one trial.
    """
    cfg = model
    counts = [int(X.shape[0])] if counts is None else [int(c) for c in counts]
    old_threads = torch.get_num_threads()
    if n_threads:
        torch.set_num_threads(int(n_threads))
    try:
        flat = X.reshape(-1, X.shape[-1])
        x_mean = flat.mean(axis=0)
        x_std = flat.std(axis=0) + 1e-6
        fam = lookup(FAMILIES, cfg.family, "model")
        if not fam.standardise:
            # keep envelopes in MVC units (NLMap's shape acts on [0, 1] activations)
            x_mean, x_std = np.zeros_like(x_mean), np.ones_like(x_std)
        gen = torch.Generator().manual_seed(int(random_state))
        torch.manual_seed(int(random_state))
        net = build_net(cfg, len(muscles), Y.shape[1])
        y_scale = Y.std(axis=0) + 1e-9
        Xn = ((X - x_mean) / x_std).astype(np.float32)
        Yn = (Y / y_scale).astype(np.float32)
        if fam.stage1:
            val_loss = _stage1(net, Xn, Yn, n_val, cfg, gen, progress)
        else:
            # h has no parameters (MVLR: h(x) = [x, 1]): stage 1 could only fit the head,
            # which stage 2 refits from a = 0 on the same features, so it is skipped
            val_loss = []
        trained = TrainedModel(cfg, net, muscles, joints, fs, x_mean, x_std, [],
                               envelope=envelope)
        H = trained.features(X)
        svd = np.linalg.svd(H, full_matrices=False)         # shared by the joints' heads
        trained.bounds = [_bounded_head(H, Y[:, j], cfg, counts, fs, svd)
                          for j in range(Y.shape[1])]
        best_epoch = stopping_epoch(val_loss, len(val_loss) + 1)[1]
        trained.info = {"epochs": len(val_loss), "best_epoch": best_epoch,
                        "val_loss": val_loss, "random_state": int(random_state),
                        "n_train": int(X.shape[0])}
        return trained
    finally:
        torch.set_num_threads(old_threads)


def _bounded_head(H: np.ndarray, y: np.ndarray, cfg: ModelConfig, counts, fs: float,
                  svd=None) -> JointBound:
    """Stage 2 for one joint (Eq. LB), with the premise diagnostics of its training
    residuals and L_B* recomputed with the effective sample size in place of n."""

    R = cfg.R if isinstance(cfg.R, str) else float(cfg.R)
    with warnings.catch_warnings():     # one log line instead (the CLI's), not a warning
        warnings.simplefilter("ignore", ZeroHeadWarning)
        head = BoundedLinearHead(delta=cfg.delta, max_steps=cfg.max_steps, stop=cfg.stop,
                                 R=R).fit(H, y, svd=svd)
    k = head.k_star_
    if k == 0:
        log.warning("%s (%s)", zero_head_message(head.C_, head.n_samples_, cfg.stop),
                    cfg.family)
    resid = y - H @ head.coef_
    diag = error_diagnostics(resid, fs=fs, segments=counts)
    lb_eff = float(l_b(head.trace_.mae[k], head.trace_.norm_a[k], C=head.C_, R=head.R_,
                       n=max(diag["n_eff"], 1.0), delta=head.delta_))
    per_trial = _trial_summary(np.split(-resid, np.cumsum(counts)[:-1]))
    return JointBound(coef=head.coef_, l_b_star=head.l_b_star_, k_star=k, C=head.C_,
                      R=head.R_, delta=head.delta_, lr=head.lr_, n=head.n_samples_,
                      train_mae=float(head.trace_.mae[k]), trace=head.trace_,
                      R_rule=head.R_rule_, diagnostics=diag, l_b_star_n_eff=lb_eff,
                      **per_trial)


#: Stage 1's optimiser class: :class:`emgdz.models.adam.Adam`, torch's update rule on its
#: multi-tensor kernels without ``torch.optim``'s per-step Python (bit-identical weights,
#: ``tests/models/test_adam.py``). Any class with torch.optim.Adam's constructor and
#: ``zero_grad``/``step`` fits (the tests put torch's own here).
OPTIMIZER = Adam


#: A validation loss counts as better than the best so far when lower by more than this
#: (normalised MSE units).
IMPROVEMENT = 1e-6


class _EarlyStop:
    """Stage 1's stopping rule, one epoch at a time: an epoch is better when its validation
    loss beats the best so far by more than :data:`IMPROVEMENT`; stop after ``patience``
    epochs in a row that are not (the one rule of :func:`_stage1` and
    :func:`stopping_epoch`)."""

    def __init__(self, patience: int) -> None:
        self.patience = patience
        self.best, self.best_epoch, self.epoch, self.wait = float("inf"), 0, 0, 0

    def update(self, loss: float) -> bool:
        """Count one more epoch with this validation loss; True when it is the best."""
        self.epoch += 1
        if loss < self.best - IMPROVEMENT:
            self.best, self.best_epoch, self.wait = loss, self.epoch, 0
            return True
        self.wait += 1
        return False

    @property
    def stop(self) -> bool:
        return self.wait >= self.patience


def stopping_epoch(val_loss: Sequence[float], patience: int) -> tuple[int, int]:
    """Where stage 1 would have stopped on the same run with another ``patience``.

    Stage 1 is deterministic for a seed and its weights up to an epoch do not depend on the
    patience, so a run's validation losses (``info["val_loss"]``) tell what any smaller
    patience gives: the epoch it stops at, and the best epoch it keeps. Equal best epochs
    mean the same weights, hence the same model (``scripts/patience_study.py``).

    Parameters
    ----------
    val_loss : sequence of float
        Validation loss after each epoch (1-based order), as stage 1 recorded it.
    patience : int
        Epochs without a better loss before stopping (at most the run's own, for the
        answer to be the run's).

    Returns
    -------
    stop, best : int
        The last epoch run and the best epoch kept.
    """
    rule = _EarlyStop(patience)
    for v in val_loss:
        if not rule.update(v) and rule.stop:      # as _stage1: a better epoch never stops
            break
    return rule.epoch, rule.best_epoch


def _stage1(net, Xn, Yn, n_val, cfg: ModelConfig, gen, progress) -> list[float]:
    """Adam on the MSE in mini-batches, early stopping on the validation rows; leaves the
    best epoch's weights in ``net`` and returns the validation loss of every epoch run."""
    n = Xn.shape[0]
    if n_val:
        Xtr, Ytr = torch.from_numpy(Xn[: n - n_val]), torch.from_numpy(Yn[: n - n_val])
        Xva, Yva = torch.from_numpy(Xn[n - n_val:]), torch.from_numpy(Yn[n - n_val:])
    else:
        Xtr, Ytr = torch.from_numpy(Xn), torch.from_numpy(Yn)
        Xva, Yva = Xtr, Ytr
    opt = OPTIMIZER(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    lossf = torch.nn.MSELoss()
    rule, best_state, losses = _EarlyStop(cfg.patience), None, []
    bar = None
    if progress:

        bar = tqdm(total=cfg.max_epochs, desc=f"{cfg.family} stage 1", unit="epoch",
                   leave=False)
    for _epoch in range(1, cfg.max_epochs + 1):
        net.train()
        perm = torch.randperm(Xtr.shape[0], generator=gen)
        for i in range(0, Xtr.shape[0], cfg.batch_size):
            idx = perm[i:i + cfg.batch_size]
            opt.zero_grad()
            loss = lossf(net(Xtr[idx]), Ytr[idx])
            loss.backward()
            opt.step()
        net.eval()
        with torch.no_grad():
            val = float(lossf(net(Xva), Yva))
        losses.append(val)
        if bar:
            bar.update(1)
            bar.set_postfix(val=f"{val:.4f}")
        if rule.update(val):
            best_state = copy.deepcopy(net.state_dict())
        elif rule.stop:
            break
    if bar:
        bar.close()
    if best_state is not None:
        net.load_state_dict(best_state)
    return losses
