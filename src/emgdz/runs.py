"""Run directories (DESIGN.md, "Run directories").

``runs/<experiment>/<run_id>/`` holds ``config.yaml`` (fully resolved), ``env.json``
(versions, git commit, seed, device), ``metrics.json``, tables, ``figures/``, ``log.txt``
and checkpoints. Every write is atomic: a temp file in the same folder, then a rename.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import json
import logging
import os
import platform
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

log = logging.getLogger("emgdz")


def _jsonable(obj: Any) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None if np.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    return obj


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode())


def write_json(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, json.dumps(_jsonable(obj), indent=2, sort_keys=False) + "\n")


def write_yaml(path: str | Path, obj: Any) -> Path:
    return atomic_write_text(path, yaml.safe_dump(_jsonable(obj), sort_keys=False))


def write_table(df, path_stem: str | Path, *, parquet: bool = True) -> list[Path]:
    """Write a DataFrame as ``<stem>.csv`` (and ``<stem>.parquet`` when pyarrow is there)."""
    stem = Path(path_stem)
    out = [atomic_write_text(stem.with_suffix(".csv"), df.to_csv(index=False))]
    if parquet:
        try:
            import io

            buf = io.BytesIO()
            df.to_parquet(buf, index=False)
            out.append(atomic_write_bytes(stem.with_suffix(".parquet"), buf.getvalue()))
        except ImportError:
            log.warning("pyarrow is not installed: %s written as CSV only", stem.name)
    return out


def git_commit() -> str | None:
    """The current git commit of the emgdz source tree, or None outside a checkout."""
    try:
        here = Path(__file__).resolve().parent
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5)
        if res.returncode != 0:
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=here, capture_output=True, text=True, timeout=5).stdout
        return res.stdout.strip() + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


def environment(seed: int | None = None) -> dict[str, Any]:
    """Versions, git commit, seed, device and thread count, for ``env.json``."""
    import importlib.metadata as md

    versions = {}
    for pkg in ("emgdz", "numpy", "scipy", "pandas", "torch", "pin", "example-robot-data",
                "matplotlib", "typer", "safetensors"):
        try:
            versions[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            versions[pkg] = None
    try:
        import torch

        threads = torch.get_num_threads()
        device = "cuda" if torch.cuda.is_available() else "cpu"
    except ImportError:  # pragma: no cover
        threads, device = None, "cpu"
    return {
        "python": platform.python_version(), "platform": platform.platform(),
        "versions": versions, "git_commit": git_commit(), "seed": seed,
        "device": device, "torch_threads": threads, "cpu_count": os.cpu_count(),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
    }


class RunDir:
    """A run directory: ``<root>/<experiment>/<run_id>/``.

    Parameters
    ----------
    path : path
        The run folder (created).
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        self._handler: logging.Handler | None = None

    @classmethod
    def create(cls, root: str | Path, experiment: str, *, run_id: str | None = None,
               config: Any = None, seed: int | None = None) -> RunDir:
        """Make a new run folder, write ``config.yaml`` and ``env.json``, start ``log.txt``."""
        if run_id is None:
            run_id = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            base = Path(root) / experiment / run_id
            i = 1
            while base.exists():
                base = Path(root) / experiment / f"{run_id}-{i}"
                i += 1
            run_id = base.name
        run = cls(Path(root) / experiment / run_id)
        if config is not None:
            write_yaml(run.path / "config.yaml", config)
        write_json(run.path / "env.json", environment(seed))
        run.start_log()
        return run

    def file(self, name: str) -> Path:
        p = self.path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_json(self, name: str, obj: Any) -> Path:
        return write_json(self.file(name), obj)

    def write_table(self, df, name: str) -> list[Path]:
        return write_table(df, self.file(name))

    def save_figure(self, fig, name: str) -> list[Path]:
        """Save a matplotlib figure as ``figures/<name>.pdf`` (vector) and ``.png`` (300 dpi,
        :func:`emgdz.plots.style.render`)."""
        from emgdz.plots.style import render

        return [atomic_write_bytes(self.file(f"figures/{name}.{ext}"), render(fig, ext))
                for ext in ("png", "pdf")]

    def start_log(self) -> None:
        """Copy the package logger's records (INFO and up) to ``log.txt``."""
        if self._handler is not None:
            return
        h = logging.FileHandler(self.path / "log.txt")
        h.setLevel(logging.INFO)
        h.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
        lg = logging.getLogger("emgdz")
        lg.addHandler(h)
        if lg.level == logging.NOTSET or lg.level > logging.INFO:
            lg.setLevel(logging.INFO)
        self._handler = h

    def close(self) -> None:
        if self._handler is not None:
            logging.getLogger("emgdz").removeHandler(self._handler)
            self._handler.close()
            self._handler = None

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"RunDir({str(self.path)!r})"
