"""A figure is not redrawn on resume when its inputs are unchanged (RunDir.figure), and is
redrawn when they changed or when its files or its record are missing or modified; the
digest behind it sees every change of contents and none of construction."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from emgdz._core.digest import digest
from emgdz.runs import RunDir

CALLS: list = []


def bars(df, title="t"):
    import matplotlib.pyplot as plt

    CALLS.append(title)
    fig, ax = plt.subplots()
    ax.bar(df["x"].astype(str), df["y"])
    ax.set_title(title)
    return fig


def other_bars(df, title="t"):
    return bars(df, title)


def _df(y=(1.0, 2.0, 3.0)):
    return pd.DataFrame({"x": ["a", "b", "c"], "y": list(y), "v": [[1, 2], [3], []]})


@pytest.fixture
def run(tmp_path):
    CALLS.clear()
    return RunDir(tmp_path / "run")


def _stamps(run):
    return {p.name: p.stat().st_mtime_ns for p in (run.path / "figures").iterdir()}


def test_unchanged_inputs_are_not_redrawn(run):
    assert run.figure("f", bars, _df(), title="one") is True
    stamps = _stamps(run)
    assert set(stamps) == {"f.png", "f.pdf"}
    # the same contents, built anew (a resume rebuilds its tables from the job results)
    assert run.figure("f", bars, _df(), title="one") is False
    assert RunDir(run.path).figure("f", bars, _df(), title="one") is False
    assert CALLS == ["one"] and _stamps(run) == stamps


@pytest.mark.parametrize("change", [
    lambda: ((_df((1.0, 2.0, 3.5)),), {"title": "one"}),        # one value
    lambda: ((_df(),), {"title": "two"}),                        # a keyword argument
    lambda: ((_df().assign(v=[[1, 2], [3], [4]]),), {"title": "one"}),   # a list cell
    lambda: ((_df()[["y", "x", "v"]],), {"title": "one"}),       # column order
    lambda: ((_df().astype({"y": "float32"}),), {"title": "one"}),   # dtype
])
def test_changed_inputs_are_redrawn(run, change):
    run.figure("f", bars, _df(), title="one")
    args, kwargs = change()
    assert run.figure("f", bars, *args, **kwargs) is True
    assert len(CALLS) == 2


def test_other_drawing_code_is_redrawn(run):
    run.figure("f", bars, _df())
    assert run.figure("f", other_bars, _df()) is True


def test_changed_plotting_code_is_redrawn(run, tmp_path, monkeypatch):
    import shutil
    from pathlib import Path

    import emgdz.plots

    fake = tmp_path / "plots"                 # a copy of emgdz/plots whose code we change
    shutil.copytree(Path(emgdz.plots.__file__).parent, fake)
    monkeypatch.setattr(emgdz.plots, "__file__", str(fake / "__init__.py"))
    run.figure("f", bars, _df())
    assert run.figure("f", bars, _df()) is False
    (fake / "style.py").write_text((fake / "style.py").read_text() + "\n# changed\n")
    assert run.figure("f", bars, _df()) is True


@pytest.mark.parametrize("damage", ["png_deleted", "pdf_deleted", "record_deleted",
                                    "png_modified", "record_garbled"])
def test_missing_or_modified_files_are_redrawn(run, damage):
    run.figure("f", bars, _df())
    fig_dir, record = run.path / "figures", run.path / ".figures" / "f.json"
    if damage == "png_deleted":
        (fig_dir / "f.png").unlink()
    elif damage == "pdf_deleted":
        (fig_dir / "f.pdf").unlink()
    elif damage == "record_deleted":
        record.unlink()
    elif damage == "png_modified":
        (fig_dir / "f.png").write_bytes(b"\x89PNG truncated")
    elif damage == "record_garbled":
        record.write_text("{not json")
    assert run.figure("f", bars, _df()) is True
    assert (fig_dir / "f.png").stat().st_size > 1000 and (fig_dir / "f.pdf").is_file()
    assert run.figure("f", bars, _df()) is False                 # and then it is current


def test_digest_sees_contents_not_construction():
    a = {"k": np.arange(6.0).reshape(2, 3), ("S1", "mvlr"): [1, 2.5, "x"], "n": None}
    b = {"n": None, ("S1", "mvlr"): [1, 2.5, "x"], "k": np.arange(6.0).reshape(2, 3).copy()}
    assert digest(a) == digest(b)
    assert digest(a) != digest({**a, "k": np.arange(6.0).reshape(3, 2)})        # shape
    assert digest(a) != digest({**a, "k": np.arange(6).reshape(2, 3)})          # dtype
    assert digest([1, 2.0]) != digest([1.0, 2.0]) != digest((1.0, 2.0))         # types
    assert digest(float("nan")) == digest(float("nan")) != digest(0.0)
    df = _df()
    assert digest(df) == digest(pd.DataFrame(df.to_dict("list")))
    assert digest(df) != digest(df.set_index(pd.Index([3, 4, 5])))               # index
    assert digest(df) != digest(df.rename(columns={"y": "z"}))


def test_resumed_evaluation_redraws_nothing_unchanged(tmp_path):
    """``emgdz evaluate`` rerun on a finished run: every job is loaded and no figure is
    redrawn (files untouched); one figure deleted is the only one drawn again."""
    from emgdz.evaluate import EvalConfig, evaluate
    from tests.conftest import simulate_cli

    data = simulate_cli(tmp_path / "c", "--subjects", "1", "--trials", "4", "--duration",
                        "4", "--seed", "5", "--jobs", "1")
    cfg = EvalConfig(quick=True, data=str(data), subjects=1, models=("mvlr",),
                     envelopes=("zero-phase",), jobs=1)
    run = evaluate("guarantee", cfg, tmp_path / "out")
    figs = run / "figures"
    stamps = {p.name: p.stat().st_mtime_ns for p in figs.iterdir()}
    assert len(stamps) >= 10
    assert evaluate("guarantee", cfg, tmp_path / "out") == run
    assert {p.name: p.stat().st_mtime_ns for p in figs.iterdir()} == stamps
    (figs / "guarantee_a.png").unlink()
    evaluate("guarantee", cfg, tmp_path / "out")
    now = {p.name: p.stat().st_mtime_ns for p in figs.iterdir()}
    assert {k for k in now if now[k] != stamps.get(k)} == {"guarantee_a.png", "guarantee_a.pdf"}


def test_figures_in_a_process_pool_write_what_serial_drawing_writes(tmp_path):
    """RunDir.figures with a pool: the same PNG bytes and records as one at a time, the
    up-to-date figures skipped, and a failing draw raises in the caller."""
    from concurrent.futures import ProcessPoolExecutor

    specs = [(f"f{i}", bars, (_df((1.0, 2.0, float(i))),), {"title": f"t{i}"})
             for i in range(3)]
    serial = RunDir(tmp_path / "serial")
    assert serial.figures(specs) == [True] * 3
    pooled = RunDir(tmp_path / "pooled")
    with ProcessPoolExecutor(2) as ex:
        assert pooled.figures(specs[:1]) == [True]
        assert pooled.figures(specs, executor=ex) == [False, True, True]
        for i in range(3):
            assert ((pooled.path / "figures" / f"f{i}.png").read_bytes()
                    == (serial.path / "figures" / f"f{i}.png").read_bytes())
            # the PDF carries its creation time: the records agree on inputs and PNG
            rec, ref = (json.loads((r.path / ".figures" / f"f{i}.json").read_text())
                        for r in (pooled, serial))
            assert (rec["inputs"], rec["png"]) == (ref["inputs"], ref["png"])
        assert pooled.figures(specs, executor=ex) == [False] * 3
        bad = [("g0", bars, (_df(),), {"title": "x"}), ("g1", bars, ("no frame",), {})]
        with pytest.raises(TypeError):
            pooled.figures(bad, executor=ex)
    assert not (pooled.path / ".figures" / "g1.json").exists()
