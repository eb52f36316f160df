"""EDF / EDF+ / BDF files, read with ``edfio`` (the EDF library MNE exports with).

Signals are grouped by sampling rate: EDF allows a different rate per signal, and each
group keeps its own (MNE's reader would upsample every signal to the highest rate). The
physical dimension of each signal (``uV``, ``mV``, ``deg``, ``Nm``...) is its declared unit.
Annotations are ignored; discontinuous (EDF+D) files are refused.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from emgdz._core.errors import EMGFileError, require
from emgdz.data.csvio import ReadLimits, check_size
from emgdz.data.formats.base import Format
from emgdz.data.signals import Signals


def _declared_records(path: Path) -> int | None:
    """The header's number of data records (bytes 236-244), None when unknown (-1)."""
    with open(path, "rb") as fh:
        fh.seek(236)
        field = fh.read(8).decode("ascii", "replace").strip()
    try:
        n = int(field)
    except ValueError:
        return None  # edfio reports the garbled header
    return n if n >= 0 else None


def read_edf(path: str | Path) -> list[Signals]:
    """Read an EDF/BDF file into one :class:`Signals` group per sampling rate.

    Parameters
    ----------
    path : str or Path
        An ``.edf`` or ``.bdf`` file (EDF+/BDF+ continuous).

    Returns
    -------
    list of Signals
        One group per sampling rate, columns in the file's signal order, each in its
        declared physical dimension.

    Raises
    ------
    EMGFileError
        Missing, unreadable, discontinuous or signal-less file, one above the size limit,
        or one holding fewer data records than its header declares (truncated).
    MissingExtraError
        ``edfio`` is not installed (the ``io`` extra).
    """
    edfio = require("edfio", "io", "reading EDF/BDF files")
    path = Path(path)
    if not path.is_file():
        raise EMGFileError(path, "file does not exist")
    check_size(path, ReadLimits())
    reader = edfio.read_bdf if path.suffix.lower() == ".bdf" else edfio.read_edf
    try:
        declared = _declared_records(path)
        with warnings.catch_warnings():  # edfio warns, then shortens a truncated file
            warnings.filterwarnings("ignore", message=r"(?i).*(incomplete data record|"
                                    r"header indicates)")
            edf = reader(path)
    except Exception as exc:  # edfio raises ValueError/struct errors on a garbled header
        raise EMGFileError(path, f"cannot be read as {path.suffix[1:].upper()} ({exc})"
                           ) from None
    if declared is not None and edf.num_data_records < declared:
        raise EMGFileError(path, f"is truncated: its header declares {declared} data "
                           f"records, the file holds {edf.num_data_records} (an incomplete "
                           "copy or download?)")
    if not getattr(edf, "is_continuous", True):
        raise EMGFileError(path, "is a discontinuous EDF+D/BDF+D file; only continuous "
                           "recordings can be read")
    by_rate: dict[float, list] = {}
    for sig in edf.signals:
        by_rate.setdefault(float(sig.sampling_frequency), []).append(sig)
    out = []
    for fs, sigs in by_rate.items():
        n = min(s.data.size for s in sigs)
        data = np.column_stack([np.asarray(s.data[:n], dtype=float) for s in sigs])
        out.append(Signals(path, tuple(s.label.strip() for s in sigs), data, fs=fs,
                           units=tuple(s.physical_dimension.strip() or None for s in sigs),
                           group=f"{fs:g} Hz signals"))
    if not out:
        raise EMGFileError(path, "has no signals")
    return out


FORMAT = Format(name="edf", description="EDF/EDF+/BDF", extensions=(".edf", ".bdf"),
                default_ext=".edf", extra="io", read=read_edf)
