"""The architecture contract (``[tool.importlinter]`` in pyproject.toml, docs/architecture.md)
holds on the package, and fails when a layer imports upward or two modules import each
other: the contract is checked by import-linter, a tool we did not write, on a copy of the
source tree with the violation added."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")

pytestmark = pytest.mark.skipif(not LINT.exists(), reason="import-linter is not installed "
                                "(dev extra)")


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {"PATH": str(Path(sys.executable).parent), "PYTHONPATH": str(root / "src"),
           "HOME": str(root)}
    return subprocess.run([str(LINT), "--config", str(root / "pyproject.toml"), "--no-cache"],
                          cwd=root, env=env, capture_output=True, text=True, timeout=120)


def _copy(tmp_path: Path) -> Path:
    dst = tmp_path / "tree"
    shutil.copytree(ROOT / "src" / "emgdz", dst / "src" / "emgdz",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", dst / "pyproject.toml")
    return dst


def test_the_package_keeps_its_contracts():
    res = _lint(ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 kept, 0 broken" in res.stdout


def _append(path: Path, line: str) -> None:
    path.write_text(path.read_text() + f"\n{line}\n")


def test_an_upward_import_breaks_the_layers(tmp_path):
    tree = _copy(tmp_path)
    _append(tree / "src/emgdz/bound/guarantee.py", "import emgdz.experiments.paper  # noqa")
    res = _lint(tree)
    assert res.returncode != 0
    assert "emgdz.bound is not allowed to import emgdz.experiments" in res.stdout


def test_a_cycle_inside_a_package_breaks_the_contract(tmp_path):
    tree = _copy(tmp_path)
    # conformal already imports nothing of guarantee; guarantee -> conformal -> guarantee
    _append(tree / "src/emgdz/bound/guarantee.py", "import emgdz.bound.conformal  # noqa")
    _append(tree / "src/emgdz/bound/conformal.py", "import emgdz.bound.guarantee  # noqa")
    res = _lint(tree)
    assert res.returncode != 0
    assert "No cycles are allowed in emgdz.bound" in res.stdout
