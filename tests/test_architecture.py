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


def _function_level_imports():
    import ast

    for p in sorted((ROOT / "src" / "emgdz").rglob("*.py")):
        lines = p.read_text().splitlines()
        tree = ast.parse("\n".join(lines))
        for fn in ast.walk(tree):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(fn):
                bodies = [getattr(node, f, None) for f in ("body", "orelse", "finalbody")]
                for body in [b for b in bodies if isinstance(b, list)]:
                    block: list = []
                    for stmt in body + [None]:
                        if isinstance(stmt, (ast.Import, ast.ImportFrom)):
                            block.append(stmt)
                            continue
                        if block:
                            first, last = block[0].lineno, block[-1].end_lineno
                            text = lines[first - 2:last]        # the line above, the block
                            yield p, first, any("# lazy:" in t for t in text)
                        block = []


def test_function_level_imports_say_why():
    """An import inside a function is kept only for an optional extra or a heavy module
    (the CLI parses first; ``import emgdz.x`` loads no more than it needs), and says so in a
    ``# lazy:`` comment on the import or on the line above its block."""
    bare = [f"{p.relative_to(ROOT)}:{ln}" for p, ln, ok in _function_level_imports() if not ok]
    assert not bare, "function-level imports without a '# lazy:' reason:\n" + "\n".join(bare)


#: Functions allowed over the limit, each with a comment in its source saying why: the
#: compiled closed-loop tick and its statement-by-statement Python twin.
LONG_KERNELS = {"src/emgdz/sim/loop.py:_ticks", "src/emgdz/sim/loop.py:run_python"}
MAX_LINES = 80


def test_functions_are_short():
    """No function has more than 80 lines of code (its docstring not counted), except the
    documented kernels of :data:`LONG_KERNELS`."""
    import ast

    long = []
    for p in sorted((ROOT / "src" / "emgdz").rglob("*.py")):
        for n in ast.walk(ast.parse(p.read_text())):
            if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            lines = n.end_lineno - n.lineno + 1
            first = n.body[0]
            if isinstance(first, ast.Expr) and isinstance(getattr(first, "value", None),
                                                          ast.Constant):
                lines -= first.end_lineno - first.lineno + 1
            name = f"{p.relative_to(ROOT)}:{n.name}"
            if lines > MAX_LINES and name not in LONG_KERNELS:
                long.append(f"{name} ({lines} lines)")
    assert not long, "functions over 80 lines of code:\n" + "\n".join(long)
