"""Project exceptions for bad files."""

from __future__ import annotations

from pathlib import Path


class EMGFileError(Exception):
    """A file of a dataset is missing, garbled or inconsistent.

    ``str(err)`` is one line naming the file and the reason.
    """

    def __init__(self, path: str | Path, reason: str):
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")
