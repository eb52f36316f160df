"""The public layout (``S1/MJ/T0/emgFilt.csv``...) as a :class:`Format`; the reader and
writer are :func:`emgdz.data.quesada.load_quesada` and :func:`~emgdz.data.quesada.write_quesada`.
"""

from __future__ import annotations

import re
from pathlib import Path

from emgdz.data.formats.base import Format, LoadRequest
from emgdz.data.mapping import Mapping
from emgdz.data.quesada import load_quesada, write_quesada
from emgdz.data.schema import PAPER_JOINTS, PAPER_MUSCLES, Dataset


def looks_public(path: Path, mapping: Mapping | None) -> bool:
    """Whether a folder holds ``S<n>/`` subject folders with a protocol folder inside.

    Parameters
    ----------
    path : Path
        The folder.
    mapping : Mapping, optional
        A mapping with a ``files.emg`` template claims the folder for its own files.

    Returns
    -------
    bool
        True when ``path`` looks like the public layout and the mapping names no EMG files.
    """
    if any(p.is_dir() and re.fullmatch(r"S\d+", p.name) and
           any(c.is_dir() and c.name != "MVC" for c in p.iterdir()) for p in path.iterdir()):
        return not (mapping and mapping.files.emg)
    return False


def _load(path: Path, request: LoadRequest) -> Dataset:
    """:func:`load_quesada` with the request's options (the mapping's muscles and joints
    when the caller gave a mapping)."""
    mp = request.mapping
    given = request.mapping_given
    return load_quesada(path, muscles=mp.muscles if given else PAPER_MUSCLES,
                        joints=mp.joint_names if given else PAPER_JOINTS,
                        protocol=request.protocol, subjects=request.subjects,
                        n_samples=request.n_samples)


FORMAT = Format(
    name="quesada", description="the public layout", load=_load, write=write_quesada,
    detect=looks_public, member_file="emgFilt.csv")
