"""Every public function and method of the library documents its parameters in numpydoc
form (a ``Parameters`` section, or ``Attributes`` for a dataclass-like class). The CLI's
commands are excluded: Typer turns their docstrings into ``--help`` and their options carry
their own help. Private modules (``emgdz._core``) and names not in ``__all__`` are
excluded."""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "emgdz"


def _public_callables():
    for p in sorted(SRC.rglob("*.py")):
        parts = p.relative_to(SRC.parent).with_suffix("").parts
        if any(x.startswith("_") and x != "__init__" for x in parts[1:]) or parts[1] == "cli":
            continue
        tree = ast.parse(p.read_text())
        names = None
        for n in tree.body:
            if isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "__all__"
                                                 for t in n.targets):
                names = set(ast.literal_eval(n.value))
        for n in tree.body:
            public = not n.name.startswith("_") if hasattr(n, "name") else False
            if not public or (names is not None and n.name not in names):
                continue
            if isinstance(n, ast.FunctionDef):
                yield p, n, n.name
            elif isinstance(n, ast.ClassDef):
                for m in n.body:
                    if (isinstance(m, ast.FunctionDef) and not m.name.startswith("_")
                            and not any(getattr(d, "id", None) == "property"
                                        for d in m.decorator_list)):
                        yield p, m, f"{n.name}.{m.name}"


def _needs_parameters(fn: ast.FunctionDef) -> bool:
    if any(getattr(d, "id", getattr(d, "attr", None)) == "overload" for d in fn.decorator_list):
        return False                     # a typing.overload stub: the implementation documents
    args = [a.arg for a in fn.args.posonlyargs + fn.args.args + fn.args.kwonlyargs]
    return bool([a for a in args if a not in ("self", "cls")] or fn.args.vararg
                or fn.args.kwarg)


def test_public_functions_document_their_parameters():
    missing = []
    for path, fn, name in _public_callables():
        doc = ast.get_docstring(fn) or ""
        if _needs_parameters(fn) and "Parameters\n" not in doc:
            missing.append(f"{path.relative_to(SRC.parent)}:{fn.lineno} {name}")
    assert not missing, (f"{len(missing)} public callables without a numpydoc Parameters "
                         "section:\n" + "\n".join(missing))
