"""Lab Streaming Layer (LSL) transport: ``emgdz run`` and ``emgdz simulate stream``.

* :func:`publish_emg` pushes raw EMG (or envelopes) as an LSL outlet in real time, in
  packets, each sample stamped with its capture time on the LSL clock; channel labels,
  units and (optionally) each channel's MVC go in the stream's ``desc``.
* :func:`run_lsl` resolves an EMG stream by name, checks it against the model (channel
  labels reordered to the model's muscle order, declared rate), runs
  :class:`~emgdz.live.runner.LiveRunner` and publishes its rows on an outlet
  (``type="Torque"``, the model rate, one channel per value, timestamps = the instant the
  values refer to).

Needs the ``live`` extra (pylsl, which bundles liblsl). LSL finds streams by multicast;
where only loopback is allowed, point ``LSLAPICFG`` to a file written by
:func:`write_loopback_config` before pylsl is first imported.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from emgdz._core.extras import require
from emgdz._core.validation import check_option
from emgdz.live.runner import LiveRunner

log = logging.getLogger("emgdz")

ENVELOPE_TYPE = "EMGEnvelope"

LOOPBACK_CFG = """\
; emgdz: LSL on this machine only (127.0.0.1), no IPv6, no multicast beyond the host
[ports]
IPv6 = disable
[multicast]
ResolveScope = machine
MachineAddresses = {127.0.0.1}
[lab]
KnownPeers = {127.0.0.1}
"""


def write_loopback_config(path: str | Path) -> Path:
    """Write an ``lsl_api.cfg`` restricting LSL to 127.0.0.1 (set ``LSLAPICFG`` to it).

    Parameters
    ----------
    path : str or Path
        The file to write (overwritten if it exists).

    Returns
    -------
    Path
        ``path``.
    """
    path = Path(path)
    path.write_text(LOOPBACK_CFG)
    return path


def _pylsl():
    return require("pylsl", "live")


def _stream_info(name: str, stype: str, labels: Sequence[str], fs: float, *,
                 units: str, extra: dict | None = None, per_channel: dict | None = None,
                 source_id: str | None = None):
    pylsl = _pylsl()
    info = pylsl.StreamInfo(name, stype, len(labels), float(fs), pylsl.cf_double64,
                            source_id or f"emgdz-{name}")
    chans = info.desc().append_child("channels")
    for i, lab in enumerate(labels):
        ch = chans.append_child("channel")
        ch.append_child_value("label", str(lab))
        ch.append_child_value("unit", units)
        for key, values in (per_channel or {}).items():
            ch.append_child_value(key, repr(float(values[i])))
    if extra:
        node = info.desc().append_child("emgdz")
        for k, v in extra.items():
            node.append_child_value(k, str(v))
    return info


def _labels_and_channel_values(info, key: str) -> tuple[list[str], list[str]]:
    labels, values = [], []
    ch = info.desc().child("channels").child("channel")
    while not ch.empty():
        labels.append(ch.child_value("label"))
        values.append(ch.child_value(key))
        ch = ch.next_sibling()
    return labels, values


def publish_emg(data: np.ndarray, fs: float, name: str, *, labels: Sequence[str],
                packet: int = 20, mvc=None, envelope: bool = False,
                wait_for_consumer: float = 0.0, realtime: bool = True,
                stop=None) -> dict:
    """Stream ``data`` (n, n_channels) as an LSL outlet, ``packet`` samples at a time.

    Each sample's timestamp is its capture time ``t_start + i / fs`` on the LSL clock, and
    a packet is pushed once its last sample's time has passed (``realtime``).

    Parameters
    ----------
    data : array of shape (n, n_channels)
        Raw EMG (V or arbitrary units) at ``fs``, or envelopes (MVC units) if ``envelope``.
    fs : float
        Sampling rate (Hz), declared as the stream's nominal rate.
    name : str
        LSL stream name.
    labels : sequence of str
        Channel labels (muscle names).
    mvc : array of shape (n_channels,), optional
        Published per channel (``<mvc>``), so a consumer can normalise raw EMG.
    wait_for_consumer : float
        Seconds to wait for an inlet before streaming (0: start at once).
    stop : threading.Event, optional
        Set to stop early.

    Returns
    -------
    dict
        ``n_samples``, ``t_start`` and ``seconds``.
    """
    pylsl = _pylsl()
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != len(labels):
        raise ValueError(f"data must have shape (n, {len(labels)}), got {data.shape}")
    if not (math.isfinite(fs) and fs > 0) or int(packet) < 1:
        raise ValueError(f"fs ({fs}) must be positive and packet ({packet}) at least 1")
    per = {"mvc": np.asarray(mvc, dtype=float)} if mvc is not None else None
    info = _stream_info(name, ENVELOPE_TYPE if envelope else "EMG", labels, fs,
                        units="MVC" if envelope else "V", per_channel=per,
                        extra={"producer": "emgdz simulate stream"})
    outlet = pylsl.StreamOutlet(info, chunk_size=int(packet))
    if wait_for_consumer > 0:
        outlet.wait_for_consumers(float(wait_for_consumer))
    t_start = pylsl.local_clock()
    n = data.shape[0]
    for a in range(0, n, int(packet)):
        if stop is not None and stop.is_set():
            n = a
            break
        b = min(n, a + int(packet))
        stamps = t_start + np.arange(a, b) / float(fs)
        if realtime:
            wait = stamps[-1] - pylsl.local_clock()
            if wait > 0:
                time.sleep(wait)
        outlet.push_chunk(np.ascontiguousarray(data[a:b]), stamps.tolist())
    seconds = pylsl.local_clock() - t_start
    time.sleep(0.2)                # let the last packet leave before the outlet closes
    del outlet
    return {"n_samples": int(n), "t_start": float(t_start), "seconds": float(seconds)}


@dataclass
class LiveResult:
    """What :func:`run_lsl` did: rows published, faults, and the timing it measured."""

    n_rows: int = 0
    n_samples: int = 0
    stream_faults: dict = field(default_factory=dict)
    watchdog_faults: int = 0
    compute_ms: list = field(default_factory=list)   # per chunk: pull -> published

    def summary(self) -> dict:
        c = np.asarray(self.compute_ms, dtype=float)
        return {"rows": self.n_rows, "samples_in": self.n_samples,
                "stream_faults": self.stream_faults, "watchdog_faults": self.watchdog_faults,
                "compute_ms_p50": float(np.percentile(c, 50)) if c.size else None,
                "compute_ms_p99": float(np.percentile(c, 99)) if c.size else None}


def resolve_inlet(name: str, timeout: float = 5.0):
    """An inlet on the LSL stream called ``name`` (clock offsets corrected, no dejitter:
    the raw timestamps are what the fault checks read).

    Parameters
    ----------
    name : str
        LSL stream name.
    timeout : float
        Seconds to wait for the stream to be found.

    Returns
    -------
    pylsl.StreamInlet

    Raises
    ------
    ValueError
        If no stream, or more than one, is named ``name``.
    MissingExtraError
        If ``pylsl`` (the ``live`` extra) is not installed.
    """
    pylsl = _pylsl()
    found = pylsl.resolve_byprop("name", name, 1, float(timeout))
    if not found:
        raise ValueError(f"--lsl-in: no LSL stream named {name!r} found within {timeout} s "
                         "(is the source running? LSLAPICFG for loopback-only networks)")
    if len(found) > 1:
        raise ValueError(f"--lsl-in: {len(found)} LSL streams are named {name!r}; "
                         "rename one")
    inlet = pylsl.StreamInlet(found[0], max_buflen=10, processing_flags=pylsl.proc_clocksync,
                              recover=False)
    return inlet


def _match_channels(model, info, name: str, kind: str):
    """Column order mapping the stream's channels to the model's muscles, and the MVC."""
    n = len(model.muscles)
    labels, mvcs = _labels_and_channel_values(info, "mvc")
    if info.channel_count() != n and not labels:
        raise ValueError(f"--lsl-in {name!r}: {info.channel_count()} channels, the model "
                         f"reads {n} ({', '.join(model.muscles)})")
    if labels and any(labels):
        missing = [m for m in model.muscles if m not in labels]
        if missing:
            raise ValueError(f"--lsl-in {name!r}: channel labels {labels} lack the model's "
                             f"muscle(s) {missing}")
        order = [labels.index(m) for m in model.muscles]
    else:
        order = list(range(n))
    mvc = None
    if kind == "raw" and mvcs and all(v for v in mvcs):
        mvc = np.array([float(mvcs[i]) for i in order])
    return order, mvc


def run_lsl(model, lsl_in: str, lsl_out: str | None = None, *, duration: float | None = None,
            mvc=None, kind: str = "auto", resolve_timeout: float = 5.0,
            rate_tolerance: float = 0.02, idle_timeout: float = 2.0,
            modulation=None) -> LiveResult:
    """Run the real-time pipeline on an LSL EMG stream and publish its output.

    Parameters
    ----------
    model : TrainedModel
    lsl_in : str
        Name of the input stream (raw EMG at its declared rate, or envelopes).
    lsl_out : str, optional
        Name of the output stream (default ``<lsl_in>-emgdz``).
    duration : float, optional
        Stop after this many seconds of stream time (default: until the stream ends).
    mvc : array of shape (n_muscles,), optional
        MVC per muscle for raw EMG (model order); default the stream's ``<mvc>`` values.
    kind : {"auto", "raw", "envelope"}
        ``auto``: envelope if the stream type is ``EMGEnvelope``, else raw.
    idle_timeout : float
        Stop when no sample has arrived for this long (s).
    modulation : optional
        Default ``DeadZone(model.t_dz)`` (T_dz = 2 L_B*).
    """

    pylsl = _pylsl()

    check_option("kind", kind, ["auto", "raw", "envelope"])
    inlet, info, kind, fs_in, order, mvc = _open_input(model, lsl_in, kind, mvc,
                                                        resolve_timeout)
    runner = LiveRunner(model, mvc=mvc, fs_in=fs_in, kind=kind, modulation=modulation,
                        rate_tolerance=rate_tolerance)
    out_name = lsl_out or f"{lsl_in}-emgdz"
    labels = runner.channel_labels(model.joints)
    out_info = _stream_info(out_name, "Torque", labels, model.fs, units="N·m",
                            extra={"family": model.config.family,
                                   "t_dz": list(map(float, model.t_dz)),
                                   "delay_s": model.delay / model.fs, "input": lsl_in})
    outlet = pylsl.StreamOutlet(out_info)
    log.info("live: %s (%s, %g Hz, %d ch) -> %s; T_dz %s N·m", lsl_in, kind, fs_in,
             len(order), out_name, np.round(model.t_dz, 3).tolist())
    res = LiveResult()
    inlet.open_stream(float(resolve_timeout))
    _pump(inlet, outlet, runner, order, res, lsl_in, duration, idle_timeout)
    res.stream_faults = dict(runner.monitor.counts)
    res.watchdog_faults = int(runner.pipe.watchdog.faults)
    time.sleep(0.2)
    del outlet
    try:
        inlet.close_stream()
    except Exception:  # noqa: BLE001 - a lost stream may refuse to close; nothing to free
        pass
    return res


def _open_input(model, lsl_in: str, kind: str, mvc, resolve_timeout: float):
    """Resolve and check the input stream: (inlet, info, kind, fs_in, channel order, mvc)."""
    inlet = resolve_inlet(lsl_in, resolve_timeout)
    info = inlet.info(float(resolve_timeout))
    if kind == "auto":
        kind = "envelope" if info.type() == ENVELOPE_TYPE else "raw"
    fs_in = info.nominal_srate()
    if not fs_in > 0:
        raise ValueError(f"--lsl-in {lsl_in!r}: irregular rate (nominal_srate 0); the EMG "
                         "stream must declare its sampling rate")
    if kind == "raw":
        ratio = fs_in / model.fs
        if abs(ratio - round(ratio)) > 1e-9 or fs_in <= 900:
            raise ValueError(f"--lsl-in {lsl_in!r}: raw EMG at {fs_in} Hz cannot feed the "
                             f"{model.fs}-Hz envelope chain (an integer multiple above 900 Hz "
                             "is needed for the 20-450 Hz band-pass)")
    order, stream_mvc = _match_channels(model, info, lsl_in, kind)
    if kind == "raw":
        mvc = stream_mvc if mvc is None else np.asarray(mvc, dtype=float)
        if mvc is None:
            raise ValueError(f"--lsl-in {lsl_in!r}: raw EMG needs an MVC per muscle; the "
                             "stream publishes none: pass --mvc")
    return inlet, info, kind, fs_in, order, mvc


def _pump(inlet, outlet, runner, order, res: LiveResult, lsl_in: str,
          duration: float | None, idle_timeout: float) -> None:
    """Pull EMG chunks, feed the pipeline and push its rows until the stream ends, the
    duration is reached or no sample arrives for ``idle_timeout`` s."""
    pylsl = _pylsl()
    from pylsl.util import LostError  # lazy: pylsl is the optional extra 'live'

    last_data = pylsl.local_clock()
    t_first = None
    while True:
        try:
            data, stamps = inlet.pull_chunk(timeout=0.002, max_samples=4096)
        except LostError:
            log.info("live: the stream %s ended", lsl_in)
            break
        now = pylsl.local_clock()
        if stamps:
            x = np.asarray(data, dtype=float)[:, order]
            rows = runner.feed(x, stamps, local_now=now)
            res.n_samples += len(stamps)
            last_data = now
            t_first = stamps[0] if t_first is None else t_first
        else:
            rows = runner.idle(now)
        if rows:
            arr = np.asarray(rows, dtype=float)
            outlet.push_chunk(np.ascontiguousarray(arr[:, 1:]), arr[:, 0].tolist())
            res.n_rows += arr.shape[0]
            if stamps:
                res.compute_ms.append((pylsl.local_clock() - now) * 1e3)
        if duration is not None and t_first is not None and runner.monitor.last is not None \
                and runner.monitor.last - t_first >= duration:
            break
        if now - last_data > idle_timeout:
            log.info("live: no data from %s for %.1f s; stopping", lsl_in, idle_timeout)
            break



__all__ = ["ENVELOPE_TYPE", "LiveResult", "publish_emg", "resolve_inlet", "run_lsl",
           "write_loopback_config"]
