"""The :class:`Format` record that describes one recording format to :mod:`emgdz.data.load`.

A format is read either file by file (``read``: one recording file to :class:`Signals`
groups, assembled into trials by the mapping's file templates) or as a whole dataset
(``load``: a folder layout with its own reader, such as the public layout or BIDS).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: the formats package must not import emgdz.data.load
    from emgdz.data.mapping import Mapping
    from emgdz.data.schema import Dataset
    from emgdz.data.signals import Signals


@dataclass(frozen=True)
class LoadRequest:
    """What :func:`emgdz.data.load` was asked for, handed to a dataset-level reader.

    Parameters
    ----------
    mapping : Mapping
        The mapping in force (the default one when the caller gave none).
    mapping_given : bool
        Whether the caller passed a mapping (the public layout then reads the mapping's
        muscles and joints instead of its own defaults).
    subjects : sequence of str, optional
        Subject ids to keep (None: all).
    protocol : str or sequence of str
        Protocol folder(s) of the public layout.
    n_samples : int, optional
        Truncate each trial to its first ``n_samples`` samples.
    """

    mapping: Mapping
    mapping_given: bool
    subjects: Sequence[str] | None
    protocol: str | Sequence[str]
    n_samples: int | None


@dataclass(frozen=True)
class Format:
    """One recording format: its name, files, optional extra, reader, writer and detection.

    Parameters
    ----------
    name : str
        The ``format=`` / ``--format`` name (lower case).
    description : str
        A few words for documentation (``"EDF/EDF+/BDF"``).
    extensions : tuple of str
        Lower-case file extensions (with the dot) of its recording files; ``()`` for a
        folder layout. :func:`emgdz.data.load.detect_format` maps a file to the format
        listing its extension.
    default_ext : str, optional
        Extension of the EMG files a folder is searched for when the mapping gives no
        ``files.emg`` template (``{subject}/{trial}<default_ext>``).
    extra : str, optional
        The optional extra (``pip install 'emgdz[<extra>]'``) its reader needs; None when
        numpy, pandas and scipy suffice.
    read : callable, optional
        ``read(path) -> list[Signals]``: one recording file to its channel groups.
    load : callable, optional
        ``load(path, request) -> Dataset``: a whole dataset in a folder layout, trials
        already truncated to ``request.n_samples``. A format has ``read`` or ``load``.
    write : callable, optional
        ``write(dataset, root) -> Path``: the writer ``emgdz data convert --to <name>`` uses.
    marker : str, optional
        A file whose presence at a folder's root makes the folder this format (checked
        before any other detection).
    detect : callable, optional
        ``detect(folder, mapping) -> bool``: a folder-layout test, checked after markers
        and before the recording extensions.
    member_file : str, optional
        A file name that, found anywhere below a folder with no recording files of any
        format, makes the folder (a part of a dataset) this format.
    companion : bool
        Its files accompany the EMG files of another format (OpenSim tables): a folder
        holding both kinds is detected as the other format.
    """

    name: str
    description: str
    extensions: tuple[str, ...] = ()
    default_ext: str | None = None
    extra: str | None = None
    read: Callable[[Path], list[Signals]] | None = None
    load: Callable[[Path, LoadRequest], Dataset] | None = None
    write: Callable[[Dataset, Path], Path] | None = None
    marker: str | None = None
    detect: Callable[[Path, Mapping | None], bool] | None = None
    member_file: str | None = None
    companion: bool = False

    def __post_init__(self) -> None:
        if (self.read is None) == (self.load is None):
            raise ValueError(f"format {self.name!r} needs exactly one of read and load")
        if self.read is not None and not self.extensions:
            raise ValueError(f"format {self.name!r} reads files but lists no extensions")

    def reader(self) -> Callable[[Path], list[Signals]]:
        """The single-file reader.

        Returns
        -------
        callable
            ``read(path) -> list[Signals]``.

        Raises
        ------
        ValueError
            The format is a folder layout read as a whole.
        """
        if self.read is None:
            raise ValueError(f"format {self.name!r} has no single-file reader")
        return self.read

    def writer(self) -> Callable[[Dataset, Path], Path]:
        """The dataset writer.

        Returns
        -------
        callable
            ``write(dataset, root) -> Path``.

        Raises
        ------
        ValueError
            The format has no writer.
        """
        if self.write is None:
            raise ValueError(f"format {self.name!r} has no writer")
        return self.write


def truncated(dataset: Dataset, n_samples: int | None) -> Dataset:
    """Cut every trial of ``dataset`` to its first ``n_samples`` samples, in place.

    Parameters
    ----------
    dataset : Dataset
        The dataset whose subjects' trial lists are replaced.
    n_samples : int, optional
        Samples to keep; None keeps everything.

    Returns
    -------
    Dataset
        ``dataset`` itself.
    """
    if n_samples is not None:
        for s in dataset:
            s.trials[:] = [t.truncate(int(n_samples)) for t in s.trials]
    return dataset
