"""The real-time assistance pipeline (paper Fig. control strategy), torch-free per tick.

    timestamped raw EMG packets --checks--> EnvelopeStream (causal) --> envelopes at 100 Hz
    --checks--> numpy model --> τ̂_h --modulation (DZ/DA/SCA/TR)--> τ_r --watchdog-->
    zero-order hold at 1 kHz

The model estimates the torque at t from the EMG up to t − delay (the delay it was trained
with, ``model.delay``). The envelopes here are causal, so the model's bound covers them
only when it was trained on causal envelopes (``train_model(envelope="causal")``, the
default); a model trained on zero-phase envelopes is accepted with a warning. Each
estimate is ready ``delay`` before the moment it refers to, and the pipeline releases it on
schedule: τ_r(t) is the modulated estimate of τ_h(t), the quantity the guarantee is about.
EMG arrives in packets that carry the sample-clock index of their first raw sample
(``start``); the envelope sample a packet completes is placed by that timestamp, so
estimates stay on schedule across lost packets.

Faults (each counted in :attr:`AssistPipeline.fault_counts` and reported to the watchdog,
which ramps τ_r to 0 and re-arms once ``rearm_samples`` fresh valid estimates have been
released, whatever the fault's length):

``stale``
    The newest valid raw sample is older than the watchdog's ``stale_after``: the stale
    reaction (last valid sample to zero assistance) is at most ``stale_after + ramp_ticks
    · dt`` plus one tick (defaults 90 + 50 = 140 ms, specified ≤ 150 ms).
``nan``
    A packet with a NaN/inf sample; it is dropped.
``raw_range`` / ``feature_range``
    A raw sample beyond ``±raw_limit`` or an envelope beyond ``env_limits`` (MVC units);
    the packet is dropped and the envelope filter state is reset (a spike never poisons
    the rest of the run).
``output``
    A non-finite model output or ``|τ̂_h| > tau_limit``.
``replay``
    A packet that starts before the end of the last one (replayed, duplicated or out of
    order); it is dropped.
``gap``
    Missing raw samples (lost packets or dropped ones). A gap up to ``stale_after`` is
    bridged (the filter state is kept); a longer one, or any reset, restarts the filter and
    its estimates are held back until the filter has settled (``settle_tol``).
``tick_jump``
    The control tick index did not advance by exactly one.
``dropped`` / ``late``
    The release ring (bounded, preallocated) overwrote an estimate not yet due, or an
    estimate was ready only after its release time.

The 1 kHz :meth:`AssistPipeline.tick` allocates nothing; all buffers are rings of fixed
size made at construction.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from emgdz.control.safety import Watchdog, _check_limit
from emgdz.emg import EnvelopeStream

log = logging.getLogger("emgdz")

#: Default raw-EMG plausibility limit, in multiples of each channel's MVC envelope peak.
RAW_LIMIT_MVC = 50.0
#: Default envelope plausibility limits (MVC units): the reader's upper limit (5 MVC); the
#: causal low-pass undershoots by up to 13 % of a drop, hence -0.5 below.
ENV_LIMITS = (-0.5, 5.0)
#: Default |τ̂_h| plausibility limit (N·m).
TAU_LIMIT = 500.0

FAULT_KINDS = ("stale", "nan", "raw_range", "feature_range", "output", "replay", "gap",
               "tick_jump", "dropped", "late")

_EMPTY, _NOT_READY, _VALID, _INVALID = -1, 0, 1, 2

# layout of the flat state of AssistPipeline.tick_block (see _tick_block): integers ...
(_FI_HAS_LAST, _FI_LAST, _FI_STALE, _FI_ARMED, _FI_GOOD, _FI_SINCE, _FI_FAULTS, _FI_JUMP,
 _FI_NSTALE, _FI_OUTPUT, _FI_TPS, _FI_CAP, _FI_STALE_TICKS, _FI_REARM, _FI_N) = range(15)
# ... and floats
_FF_GAIN, _FF_LV0, _FF_LV1, _FF_DT, _FF_T_NEWEST, _FF_STALE_AFTER, _FF_RAMP, _FF_N = range(8)


class AssistPipeline:
    """EMG -> τ_r for one subject's trained model.

    Parameters
    ----------
    model : emgdz.models.TrainedModel
    modulation : callable
        ``DeadZone(model.t_dz)``, ``Direct()``, ``Scaled(s)`` or ``Transparent()``.
    mvc : array of shape (n_muscles,)
        MVC normalisation of the envelope stream.
    fs_raw : float
        Raw EMG rate (Hz); ``fs_raw · tick_dt`` must be an integer.
    tick_dt : float
        Control tick (s), 1e-3.
    watchdog : Watchdog, optional
        Default ``Watchdog(stale_after=0.09, ramp_ticks=50, rearm_samples=10)``.
    raw_limit : float or array of shape (n_muscles,), optional
        Plausible |raw EMG| per channel; default ``RAW_LIMIT_MVC · mvc``.
    env_limits : (float, float)
        Plausible envelope range (MVC units).
    tau_limit : float
        Plausible |τ̂_h| (N·m).
    settle_tol : float
        After a filter restart, estimates are held back until the envelope low-pass' step
        response is within this fraction of its final value (0.05: 0.41 s at 3 Hz).
    warn_envelope : bool
        Log a warning when the model was not trained on causal envelopes (default True;
        False where running one online is the point, as in experiment 2's zero-phase
        comparison, whose report says so once).
    """

    def __init__(self, model, modulation, *, mvc, fs_raw: float = 2000.0,
                 tick_dt: float = 1e-3, watchdog: Watchdog | None = None,
                 raw_limit=None, env_limits=ENV_LIMITS, tau_limit: float = TAU_LIMIT,
                 settle_tol: float = 0.05, warn_envelope: bool = True):
        self.model = model
        if warn_envelope and getattr(model, "envelope", "zero-phase") != "causal":
            log.warning("the model was trained on %s envelopes but the real-time pipeline "
                        "computes causal ones: its bound L_B* and T_dz do not cover the "
                        "online estimate", getattr(model, "envelope", "zero-phase"))
        self.modulation = modulation
        self.predictor = model.numpy_predictor()
        n_ch = len(model.muscles)
        self.stream = EnvelopeStream(fs_raw, n_ch, mvc=mvc, fs_out=model.fs,
                                     channels=model.muscles, fast_blocks=True)
        self.fs = float(model.fs)
        self.fs_raw = float(fs_raw)
        self.dt = _check_limit("tick_dt", tick_dt)
        self.delay = int(model.delay)
        self.window = int(model.window)
        self.sequence = bool(model.config.sequence)
        self.ticks_per_sample = int(round(1.0 / (self.fs * tick_dt)))
        rpt = self.fs_raw * self.dt
        if abs(rpt - round(rpt)) > 1e-9 or round(rpt) < 1:
            raise ValueError(f"fs_raw ({fs_raw}) · tick_dt ({tick_dt}) must be a positive "
                             f"integer")
        self.watchdog = watchdog or Watchdog(stale_after=0.09, ramp_ticks=50,
                                             rearm_samples=10, dt=tick_dt)
        m = np.ones(n_ch) if mvc is None else np.broadcast_to(
            np.asarray(mvc, dtype=float), (n_ch,))
        lim = RAW_LIMIT_MVC * m if raw_limit is None else np.broadcast_to(
            np.asarray(raw_limit, dtype=float), (n_ch,))
        for i, v in enumerate(lim):
            _check_limit(f"raw_limit[{i}] ({model.muscles[i]})", v)
        self.raw_limit = np.array(lim, dtype=float)
        self._raw_lim_min = float(self.raw_limit.min())
        lo, hi = (float(v) for v in env_limits)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0.0 < hi):
            raise ValueError(f"env_limits ({env_limits}) must be finite with lo < 0 < hi")
        self.env_limits = (lo, hi)
        self.tau_limit = _check_limit("tau_limit", tau_limit)
        tol = _check_limit("settle_tol", settle_tol)
        if tol >= 1.0:
            raise ValueError(f"settle_tol ({settle_tol}) must be < 1")
        self.warmup = self.window + self.stream.settle_samples(tol)
        self._bridge = int(self.watchdog.stale_after * self.fs_raw)
        cap = 1 << max(8, (self.window + self.delay + 64).bit_length())
        self._cap = cap
        self._env = np.zeros((cap, n_ch))          # ring of envelope samples, by index
        self._idx = np.empty(self.window, dtype=np.int64)
        self._win_offsets = np.arange(self.window, dtype=np.int64)
        self._seq = np.zeros((self.window, n_ch))
        self._rel_i = np.full(cap, -1, dtype=np.int64)   # ring of estimates to release
        self._rel_state = np.full(cap, _EMPTY, dtype=np.int8)
        self._rel_v = np.zeros((cap, 2))
        self.fault_counts = dict.fromkeys(FAULT_KINDS, 0)
        self._flat_i = np.zeros(_FI_N, dtype=np.int64)    # tick_block's flat state
        self._flat_f = np.zeros(_FF_N)
        self.tau_hat_log: np.ndarray | None = None
        self._log_first = 0
        self.last_index = -1           # 100-Hz sample index of the latest modulated estimate
        self.reset()

    def reset(self) -> None:
        self.stream.reset()
        self.watchdog.reset()
        self.n_env = 0                 # envelope samples accepted
        self._next_raw = None          # expected start of the next packet (raw index)
        self._next_env = None          # the same for envelope packets (envelope index)
        self._env_end = None           # envelope index after the last accepted envelope row
        self._valid_end = None         # raw index after the last filtered sample
        self._need_restart = True
        self._run_start = 0            # envelope index where the current filter run began
        self._t_newest = -math.inf     # time of the newest valid raw sample (s)
        self._last_k: int | None = None
        self._stale = True
        self._rel_i.fill(-1)
        self._rel_state.fill(_EMPTY)
        for k in self.fault_counts:
            self.fault_counts[k] = 0
        if self.tau_hat_log is not None:
            self.tau_hat_log.fill(np.nan)

    def record(self, n_samples: int, first: int = 0) -> None:
        """Keep the online estimate τ̂_h of every 100-Hz sample ``first <= i < first +
        n_samples`` in ``tau_hat_log[i - first]`` (N·m, NaN where none was made),
        preallocated here so that the loop itself does not allocate. Used to check the
        guarantee online.

        Parameters
        ----------
        n_samples : int
            Number of 100-Hz samples to keep (the trial's length at the model rate);
            estimates for later samples are not recorded.
        first : int
            The sample the log starts at (default 0; :meth:`resume` sets it to the
            trial's first sample on the session's clock).
        """
        self.tau_hat_log = np.full((int(n_samples), 2), np.nan)
        self._log_first = int(first)

    @property
    def next_tick(self) -> int:
        """The control tick that follows the last one run (0 before any)."""
        return 0 if self._last_k is None else self._last_k + 1

    def resume(self, n_samples: int) -> int:
        """Continue the session with a new trial, without restarting anything: the
        envelope filter, the model window, the estimates scheduled for release and the
        watchdog's state carry on, as they do in a real session where acquisition and
        the pipeline keep running between the trials of a block. Only the per-trial
        records restart: the fault counters and the τ̂_h log (:meth:`record`, from the
        trial's first sample).

        The trial's ticks continue the session's clock: its tick 0 is the returned offset
        (the next tick, rounded up to a whole model sample; a shortfall of raw EMG below
        the watchdog's ``stale_after`` is bridged as a gap).

        Parameters
        ----------
        n_samples : int
            The new trial's length in model samples (for the τ̂_h log).

        Returns
        -------
        int
            The tick offset: the trial's tick k is the session's tick ``k + offset``.
        """
        tps = self.ticks_per_sample
        offset = -(-self.next_tick // tps) * tps
        for k in self.fault_counts:
            self.fault_counts[k] = 0
        self.watchdog.faults = 0
        if self._last_k is not None:
            self._last_k = offset - 1          # the rounding is no tick jump
        self.record(n_samples, offset // tps)
        return offset

    @property
    def pending(self) -> int:
        """Estimates waiting for their release tick (bounded by the ring size)."""
        return int((self._rel_i >= 0).sum())

    def _fault(self, kind: str) -> None:
        self.fault_counts[kind] += 1
        self.watchdog.fault()

    # --- input side (packets) ------------------------------------------------------------
    def push_raw(self, chunk: np.ndarray, start: int) -> None:
        """Feed one packet of raw EMG.

        Parameters
        ----------
        chunk : array of shape (k, n_muscles)
            Raw EMG at ``fs_raw``.
        start : int
            Sample-clock index of ``chunk[0]`` (raw samples since the start of the trial:
            time ``start / fs_raw`` s, on the same clock as the control ticks).
        """
        chunk, start = self._packet(chunk, start, "_next_raw", "EMG chunk")
        if chunk is None:
            return
        lim = self._raw_lim_min
        # fast path: two reductions to scalars (NaN fails both comparisons)
        if not (chunk.max() <= lim and chunk.min() >= -lim):
            peak = np.abs(chunk).max(axis=0)
            if not np.isfinite(peak).all():
                self._fault("nan")              # the samples are missing from the filter
                return
            if (peak > self.raw_limit).any():
                self._fault("raw_range")
                self._need_restart = True
                return
        self._accept(chunk, start)

    def _packet(self, x, start: int, clock: str, what: str):
        """Shape check, then the packet clock (``clock`` names the attribute holding the
        expected next index): a packet starting before it is a ``replay`` fault. Returns
        (array, start), or (None, None) for an empty or refused packet."""
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.stream.n_channels:
            raise ValueError(f"{what} must have shape (k, {self.stream.n_channels}), got "
                             f"{x.shape}")
        start = int(start)
        if x.shape[0] == 0:
            return None, None
        nxt = getattr(self, clock)
        if nxt is not None and start < nxt:
            self._fault("replay")               # replayed, duplicated or out of order
            return None, None
        setattr(self, clock, start + x.shape[0])
        return x, start

    def push_envelope(self, rows: np.ndarray, start: int) -> None:
        """Feed envelope samples (k, n_muscles) at the model rate, MVC-normalised, from a
        source that computes envelopes itself (e.g. an LSL envelope stream).

        ``start`` is the envelope-sample index of ``rows[0]`` (samples at ``fs`` since the
        start of the stream, on the clock of the control ticks). The same faults as for raw
        packets apply (``replay``, ``nan``, ``feature_range``, ``gap``); there is no filter
        to settle, so estimates are released once a model window is full.

        Parameters
        ----------
        rows : array of shape (k, n_muscles)
            Envelope samples at the model rate ``fs`` (MVC units).
        start : int
            Envelope-sample index of ``rows[0]``.

        Raises
        ------
        ValueError
            If ``rows`` is not of shape (k, n_muscles).
        """
        rows, start = self._packet(rows, start, "_next_env", "envelope chunk")
        if rows is None:
            return
        n = rows.shape[0]
        lo_r, hi_r = rows.min(axis=0), rows.max(axis=0)
        if not (np.isfinite(lo_r).all() and np.isfinite(hi_r).all()):
            self._fault("nan")
            return
        lo, hi = self.env_limits
        if lo_r.min() < lo or hi_r.max() > hi:
            self._fault("feature_range")
            self._env_end = None                # the window restarts after the bad rows
            return
        if self._env_end is None or start > self._env_end:
            if self._env_end is not None:
                self._fault("gap")
            # no filter to settle: only a full window is needed after a break
            self._run_start = start - (self.warmup - self.window)
        for r in range(n):
            j = start + r
            self._env[j % self._cap] = rows[r]
            self.n_env += 1
            self._predict(j)
        self._env_end = start + n
        self._t_newest = (start + n - 1) / self.fs

    def _restart(self, start: int) -> None:
        self.stream.reset()
        self.stream.align(start)
        self._run_start = -(-start // self.stream.decimation)
        self._need_restart = False

    def _accept(self, chunk: np.ndarray, start: int) -> None:
        dec = self.stream.decimation
        if self._valid_end is not None and start > self._valid_end:
            self._fault("gap")
            if start - self._valid_end > self._bridge:
                self._need_restart = True
            else:
                self.stream.align(start)          # bridge: keep the filter state
        if self._need_restart:
            self._restart(start)
        rows = self.stream.process(chunk, validate=False)     # checked above
        j0 = -(-start // dec)
        lo, hi = self.env_limits
        n = rows.shape[0]
        # the rows' range check in two reductions (the per-row minima and maxima)
        r_min, r_max = rows.min(axis=1), rows.max(axis=1)
        bad = ((r_min < lo) | (r_max > hi)).tolist()
        # the packet's estimates in one product (4HNN), for the rows before any bad one
        pre = None
        block = getattr(self.predictor, "predict_block", None)
        if block is not None and not self.sequence and n > 1:
            ok = (r_min >= lo) & (r_max <= hi)
            n_ok = n if ok.all() else int(np.argmin(ok))
            if n_ok > 1:
                pre = block(rows[:n_ok])
        for r in range(n):
            row = rows[r]
            if bad[r]:
                self._fault("feature_range")
                self._need_restart = True
                self.stream.reset()
                self._valid_end = start + chunk.shape[0]
                return
            j = j0 + r
            self._env[j % self._cap] = row
            self.n_env += 1
            self._predict(j, None if pre is None or r >= pre.shape[0] else pre[r])
        self._valid_end = start + chunk.shape[0]
        self._t_newest = (self._valid_end - 1) / self.fs_raw

    def _predict(self, j: int, tau_hat: np.ndarray | None = None) -> None:
        """Schedule the estimate made from envelope sample j (``tau_hat``: already computed
        for it, by the packet's block prediction)."""
        i = j + self.delay                      # the 100-Hz sample this estimate is for
        s = i % self._cap
        now = -1 if self._last_k is None else self._last_k // self.ticks_per_sample
        if i <= now:
            self.fault_counts["late"] += 1
            self.watchdog.fault()
            return
        old = self._rel_i[s]
        if old >= 0 and old != i and old > now:
            self._fault("dropped")             # drop the oldest undelivered estimate
        self._rel_i[s] = i
        if j - self._run_start + 1 < self.warmup:
            self._rel_state[s] = _NOT_READY
            return
        if tau_hat is None and self.sequence:
            np.add(self._win_offsets, j - self.window + 1, out=self._idx)   # j-W+1 .. j
            np.remainder(self._idx, self._cap, out=self._idx)
            np.take(self._env, self._idx, axis=0, out=self._seq)
            tau_hat = self.predictor.predict_into(self._seq)
        elif tau_hat is None:
            tau_hat = self.predictor.predict_into(self._env[j % self._cap])
        t1, t2 = float(tau_hat[0]), float(tau_hat[1])
        rec = self.tau_hat_log
        r = i - self._log_first
        if rec is not None and 0 <= r < rec.shape[0]:
            rec[r, 0] = t1
            rec[r, 1] = t2
        lim = self.tau_limit
        # a NaN/inf anywhere in the features propagates to the output: one check suffices
        if math.isfinite(t1) and math.isfinite(t2) and abs(t1) <= lim and abs(t2) <= lim:
            self.last_index = i                 # the sample being modulated (for wrappers)
            v1, v2 = self.modulation.pair(t1, t2)
            self._rel_state[s] = _VALID
            self._rel_v[s, 0] = v1
            self._rel_v[s, 1] = v2
        else:
            self._rel_state[s] = _INVALID

    # --- output side (1 kHz) -------------------------------------------------------------
    def tick(self, k: int) -> tuple[float, float]:
        """τ_r for control tick k (zero-order hold between 100 Hz samples).

        Parameters
        ----------
        k : int
            Control tick index (ticks of ``tick_dt`` since the start of the trial, on the
            clock of the packets' ``start``); it should advance by one per call, else a
            ``tick_jump`` fault is counted.

        Returns
        -------
        (float, float)
            τ_r per joint (N·m), scaled by the watchdog's gain; never NaN.
        """
        wd = self.watchdog
        last = self._last_k
        if last is not None and k != last + 1:
            self._fault("tick_jump")
        self._last_k = k
        stale = k * self.dt - self._t_newest > wd.stale_after
        if stale and not self._stale:
            self._fault("stale")
        self._stale = stale
        if k % self.ticks_per_sample == 0:
            i = k // self.ticks_per_sample
            s = i % self._cap
            if self._rel_i[s] == i:
                self._rel_i[s] = -1
                state = self._rel_state[s]
                if stale or state == _NOT_READY:
                    wd.hold()
                elif state == _VALID:
                    wd.sample(True, (self._rel_v[s, 0], self._rel_v[s, 1]))
                else:
                    self.fault_counts["output"] += 1
                    wd.sample(False)
        wd.tick()
        out = wd.output()
        if not (math.isfinite(out[0]) and math.isfinite(out[1])):   # pragma: no cover
            return 0.0, 0.0
        return out

    def tick_block(self, k0: int, k1: int, out: np.ndarray) -> np.ndarray:
        """τ_r of control ticks k0..k1-1 into ``out`` (N·m, shape (k1 − k0, 2)): exactly
        what :meth:`tick` returns for k = k0, ..., k1 − 1 called in turn, and the same
        state afterwards (tick clock, stale flag, release ring, ``fault_counts``, the
        watchdog), with no packet pushed in between.

        With numba (see :mod:`emgdz._core.jit`) the ticks run as one compiled call of
        :func:`_tick_block` on the pipeline's state in flat arrays, the same operations in
        the same order as :meth:`tick` and the :class:`Watchdog` methods (bit-identical
        outputs). Without numba, with ``EMGDZ_JIT=0``, for ``out`` not float64, or for a
        subclass overriding :meth:`tick` or a watchdog method, it is the loop over
        :meth:`tick` itself (the reference).

        Parameters
        ----------
        k0 : int
            First control tick.
        k1 : int
            One past the last control tick (``k1 >= k0``).
        out : ndarray of shape (k1 − k0, 2)
            Written with τ_r per tick and joint (N·m).

        Returns
        -------
        out : ndarray of shape (k1 − k0, 2)
            ``out`` itself.

        Raises
        ------
        ValueError
            If ``k1 < k0`` or ``out`` is not an array of shape (k1 − k0, 2).
        """
        k0, k1 = int(k0), int(k1)
        if k1 < k0:
            raise ValueError(f"k1 ({k1}) must be >= k0 ({k0})")
        if not isinstance(out, np.ndarray) or out.shape != (k1 - k0, 2):
            raise ValueError(f"out must be an array of shape ({k1 - k0}, 2), got "
                             f"{getattr(out, 'shape', type(out).__name__)}")
        kernel = _tick_kernel() if self._flat_ok(out) else None
        if kernel is None:
            tick = self.tick
            for k in range(k0, k1):
                out[k - k0] = tick(k)
        else:
            self._tick_flat(kernel, k0, k1, out)
        return out

    def _flat_ok(self, out: np.ndarray) -> bool:
        """Whether :func:`_tick_block` computes what :meth:`tick` does here."""
        wd = type(self.watchdog)
        return (out.dtype == np.float64 and out.flags.writeable
                and type(self).tick is AssistPipeline.tick
                and type(self)._fault is AssistPipeline._fault
                and all(getattr(wd, m) is getattr(Watchdog, m)
                        for m in ("tick", "output", "sample", "hold", "fault", "_fault")))

    def _tick_flat(self, kernel, k0: int, k1: int, out: np.ndarray) -> None:
        """Run ``kernel`` (:func:`_tick_block`, compiled or not) on the state packed into
        flat arrays, then unpack it."""
        wd, fc = self.watchdog, self.fault_counts
        si, sf = self._flat_i, self._flat_f
        last = self._last_k
        si[_FI_HAS_LAST] = last is not None
        si[_FI_LAST] = 0 if last is None else last
        si[_FI_STALE] = self._stale
        si[_FI_ARMED] = wd.armed
        si[_FI_GOOD] = wd.good
        si[_FI_SINCE] = wd.since
        si[_FI_FAULTS] = wd.faults
        si[_FI_JUMP] = fc["tick_jump"]
        si[_FI_NSTALE] = fc["stale"]
        si[_FI_OUTPUT] = fc["output"]
        si[_FI_TPS] = self.ticks_per_sample
        si[_FI_CAP] = self._cap
        si[_FI_STALE_TICKS] = wd.stale_ticks
        si[_FI_REARM] = wd.rearm_samples
        sf[_FF_GAIN] = wd.gain
        sf[_FF_LV0], sf[_FF_LV1] = wd.last_valid
        sf[_FF_DT] = self.dt
        sf[_FF_T_NEWEST] = self._t_newest
        sf[_FF_STALE_AFTER] = wd.stale_after
        sf[_FF_RAMP] = wd.ramp
        kernel(k0, k1, si, sf, self._rel_i, self._rel_state, self._rel_v, out)
        if k1 > k0:
            self._last_k = int(si[_FI_LAST])
        self._stale = bool(si[_FI_STALE])
        wd.armed = bool(si[_FI_ARMED])
        wd.good = int(si[_FI_GOOD])
        wd.since = int(si[_FI_SINCE])
        wd.faults = int(si[_FI_FAULTS])
        fc["tick_jump"] = int(si[_FI_JUMP])
        fc["stale"] = int(si[_FI_NSTALE])
        fc["output"] = int(si[_FI_OUTPUT])
        wd.gain = float(sf[_FF_GAIN])
        wd.last_valid = (float(sf[_FF_LV0]), float(sf[_FF_LV1]))


# One long kernel on purpose: numba compiles it to one loop over the block's ticks, with the
# pipeline state in local variables (split into functions, each call would read and write
# the flat state arrays again); every step maps to a method of AssistPipeline or Watchdog.
def _tick_block(k0, k1, si, sf, rel_i, rel_state, rel_v, out):
    """:meth:`AssistPipeline.tick` for k = k0..k1-1 (with the :class:`Watchdog` methods it
    calls inlined) on flat state: ``si`` (int64) and ``sf`` (float64) in the ``_FI_*`` /
    ``_FF_*`` layouts, updated in place, the release ring (``rel_i``, ``rel_state``,
    ``rel_v``) and τ_r into ``out`` (k1 − k0, 2). Plain Python here (this module does not
    import numba); :meth:`AssistPipeline.tick_block` runs it compiled."""
    has_last, last, was_stale = si[_FI_HAS_LAST] != 0, si[_FI_LAST], si[_FI_STALE] != 0
    armed, good, since, faults = si[_FI_ARMED] != 0, si[_FI_GOOD], si[_FI_SINCE], \
        si[_FI_FAULTS]
    n_jump, n_stale, n_output = si[_FI_JUMP], si[_FI_NSTALE], si[_FI_OUTPUT]
    tps, cap, stale_ticks, rearm = si[_FI_TPS], si[_FI_CAP], si[_FI_STALE_TICKS], \
        si[_FI_REARM]
    gain, lv0, lv1 = sf[_FF_GAIN], sf[_FF_LV0], sf[_FF_LV1]
    dt, t_newest, stale_after, ramp = sf[_FF_DT], sf[_FF_T_NEWEST], sf[_FF_STALE_AFTER], \
        sf[_FF_RAMP]
    for k in range(k0, k1):
        if has_last and k != last + 1:
            n_jump += 1                         # _fault("tick_jump") -> Watchdog._fault
            if armed:
                faults += 1
            armed = False
            good = 0
        has_last = True
        last = k
        stale = k * dt - t_newest > stale_after
        if stale and not was_stale:
            n_stale += 1                        # _fault("stale")
            if armed:
                faults += 1
            armed = False
            good = 0
        was_stale = stale
        if k % tps == 0:
            i = k // tps
            s = i % cap
            if rel_i[s] == i:
                rel_i[s] = -1
                state = rel_state[s]
                if stale or state == _NOT_READY:
                    since = 0                   # Watchdog.hold
                    good = 0
                elif state == _VALID:
                    since = 0                   # Watchdog.sample(True, value)
                    good += 1
                    lv0 = rel_v[s, 0]
                    lv1 = rel_v[s, 1]
                    if not armed and good >= rearm:
                        armed = True
                else:
                    n_output += 1               # Watchdog.sample(False)
                    since = 0
                    if armed:
                        faults += 1
                    armed = False
                    good = 0
        since += 1                              # Watchdog.tick
        if since > stale_ticks and (armed or good != 0):
            if armed:
                faults += 1
            armed = False
            good = 0
        if armed:
            g = gain + ramp                     # min(1.0, gain + ramp)
            gain = g if g < 1.0 else 1.0
        else:
            g = gain - ramp                     # max(0.0, gain - ramp)
            gain = g if g > 0.0 else 0.0
        o1, o2 = gain * lv0, gain * lv1         # Watchdog.output
        if not (math.isfinite(o1) and math.isfinite(o2)):   # pragma: no cover
            o1 = o2 = 0.0
        out[k - k0, 0] = o1
        out[k - k0, 1] = o2
    si[_FI_HAS_LAST] = has_last
    si[_FI_LAST] = last
    si[_FI_STALE] = was_stale
    si[_FI_ARMED] = armed
    si[_FI_GOOD] = good
    si[_FI_SINCE] = since
    si[_FI_FAULTS] = faults
    si[_FI_JUMP] = n_jump
    si[_FI_NSTALE] = n_stale
    si[_FI_OUTPUT] = n_output
    sf[_FF_GAIN] = gain
    sf[_FF_LV0] = lv0
    sf[_FF_LV1] = lv1


def _tick_kernel():
    """The compiled :func:`_tick_block`, or None when numba is absent or disabled (also
    within :func:`emgdz._core.jit.reference_path`): :func:`emgdz._core.jit.compiled`,
    imported on first use, so that the control package stays importable, and light,
    without numba."""
    from emgdz._core import jit as _jit  # lazy: numba (importing this module does not load it)

    return _jit.compiled(_tick_block)
