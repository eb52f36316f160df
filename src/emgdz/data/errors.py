"""Project exceptions for bad files and missing optional dependencies."""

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


class MissingExtraError(ImportError):
    """An optional dependency is not installed; ``str(err)`` names the extra to install."""

    def __init__(self, package: str, extra: str, what: str):
        self.package = package
        self.extra = extra
        super().__init__(f"{what} needs the optional package {package!r}: "
                         f"pip install 'emgdz[{extra}]'")


def require(module: str, extra: str, what: str, package: str | None = None):
    """Import an optional module, or raise :class:`MissingExtraError` naming the extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(package or module, extra, what) from None
