"""The numba cache directories of other source versions are removed once no process has
used them for PRUNE_AFTER_DAYS days (emgdz._core.jit.prune); nothing else is touched."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from emgdz._core import jit as _jit

DAY = 86400.0


def _aged(path, days: float, *, file: bool = False):
    if file:
        path.write_text("x")
    else:
        path.mkdir()
        (path / "f.nbi").write_text("index")
    t = time.time() - days * DAY
    os.utime(path, (t, t))
    return path


def test_prune_removes_only_old_sibling_caches(tmp_path, monkeypatch):
    cur = _aged(tmp_path / "0123456789abcdef", 90)            # in use, however old
    old = _aged(tmp_path / "fedcba9876543210", 31)
    recent = _aged(tmp_path / "aaaaaaaaaaaaaaaa", 5)
    keep = [_aged(tmp_path / "notes", 90),                    # not a cache name
            _aged(tmp_path / "emgdz-bbbbbbbbbbbbbbbb", 90),   # the other naming scheme
            _aged(tmp_path / "cccccccccccccccc", 90, file=True),   # a file
            _aged(tmp_path / "0123456789abcde", 90)]          # 15 digits
    link = tmp_path / "dddddddddddddddd"
    link.symlink_to(_aged(tmp_path / "target", 90))
    os.utime(link, (time.time() - 90 * DAY,) * 2, follow_symlinks=False)
    renamed, deleted = [], []
    real_rename, real_rmtree = os.rename, shutil.rmtree
    monkeypatch.setattr(os, "rename", lambda a, b: renamed.append(Path(a)) or real_rename(a, b))
    monkeypatch.setattr(shutil, "rmtree",
                        lambda p, **k: deleted.append(Path(p)) or real_rmtree(p, **k))
    assert _jit.prune(cur) == [old]
    assert renamed == [old]                                    # only it: never cur, the
    assert [p.name for p in deleted] == [f".{old.name}.pruned-{os.getpid()}"]  # link...
    assert not old.exists() and not deleted[0].exists()
    assert all(p.exists() for p in [cur, recent, link, *keep])
    assert (tmp_path / "target" / "f.nbi").exists()           # the link's target too
    assert time.time() - cur.stat().st_mtime < 60              # marked as used now
    assert _jit.prune(cur, days=1) == [recent]


def test_prune_in_numba_cache_dir_touches_only_emgdz_names(tmp_path):
    cur = _aged(tmp_path / "emgdz-0123456789abcdef", 1)
    old = _aged(tmp_path / "emgdz-fedcba9876543210", 60)
    foreign = _aged(tmp_path / "fedcba9876543210", 60)         # someone else's
    assert _jit.prune(cur) == [old]
    assert foreign.exists()


def test_prune_ignores_a_missing_folder(tmp_path):
    assert _jit.prune(tmp_path / "gone" / "0123456789abcdef") == []


@pytest.mark.skipif(not _jit.ENABLED, reason="numba is not installed or EMGDZ_JIT=0")
def test_importing_the_loop_prunes_old_caches(tmp_path):
    old = _aged(tmp_path / "emgdz-fedcba9876543210", 60)
    recent = _aged(tmp_path / "emgdz-aaaaaaaaaaaaaaaa", 1)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c",
                          "from emgdz._core import jit as _jit; print(_jit._CACHE_DIR)"],
                         env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert out.startswith(str(tmp_path / "emgdz-")) and os.path.isdir(out)
    assert not old.exists() and recent.exists()


def test_no_home_directory_falls_back_to_a_private_temp_folder(tmp_path, monkeypatch):
    """Without HOME (and no passwd entry: Path.home() raises) the cache goes to a private
    folder of the temporary directory, whose siblings are not pruned; a folder there that
    is not private (another user's, or writable by others) is not used."""
    def no_home():
        raise RuntimeError("Could not determine home directory.")

    for v in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setattr(Path, "home", staticmethod(no_home))
    monkeypatch.setattr(_jit.tempfile, "gettempdir", lambda: str(tmp_path))
    private = tmp_path / f"emgdz-numba-{os.getuid()}"
    old = _aged(private, 0) / "fedcba9876543210"
    _aged(old, 60)
    got = Path(_jit._cache_dir())
    assert got.parent == private and old.exists()             # not pruned there
    private.chmod(0o777)                                       # writable by others
    assert _jit._cache_dir() is None
