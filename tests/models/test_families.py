"""The model-family registry (emgdz.models.families): lookups, and every consumer derived
from it."""

import ast
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import emgdz.models.families as families
from emgdz.models import nets
from emgdz.models.config import _ALIASES, MODEL_NAMES, ModelConfig, model_config
from emgdz.models.export import NumpyPredictor
from emgdz.models.families import FAMILIES, Family, family, names_text
from emgdz.models.train import build_net, fit_arrays

PAPER_ORDER = ["mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm"]


def test_the_paper_s_families_in_its_order():
    assert list(FAMILIES) == PAPER_ORDER
    assert all(name == f.name == f.name.lower() for name, f in FAMILIES.items())
    assert [f.label for f in FAMILIES.values()] == ["MVLR", "NLMap", "4HNN", "LSTM",
                                                    "CNN-LSTM"]
    assert [n for n, f in FAMILIES.items() if f.sequence] == ["lstm", "cnn_lstm"]
    assert [n for n, f in FAMILIES.items() if not f.stage1] == ["mvlr"]
    assert [n for n, f in FAMILIES.items() if not f.standardise] == ["mvlr", "nlmap"]
    assert names_text() == "mvlr, nlmap, 4hnn, lstm or cnn_lstm"


@pytest.mark.parametrize(("name", "want"), [
    ("4hnn", "4hnn"), ("4HNN", "4hnn"), ("hnn", "4hnn"), ("4-HNN", "4hnn"),
    ("cnn-lstm", "cnn_lstm"), ("CNNLSTM", "cnn_lstm"), ("MVLR", "mvlr")])
def test_names_and_aliases_resolve(name, want):
    assert family(name) is FAMILIES[want]
    assert model_config(name).family == want


def test_an_unknown_name_lists_the_valid_ones_with_a_close_match():
    msg = ("unknown model 'lstn': valid names are ['4hnn', 'cnn_lstm', 'lstm', 'mvlr', "
           "'nlmap']; did you mean 'lstm'?")
    for call in (family, model_config):
        with pytest.raises(ValueError) as e:
            call("LSTN")
        assert str(e.value) == msg
    with pytest.raises(ValueError, match=r"unknown model 'zzz': valid names are \[.*\]$"):
        family("zzz")


def test_consumers_derive_from_the_registry():
    from emgdz.cli.evaluate import ALL
    from emgdz.evaluate import EvalConfig
    from emgdz.plots import style

    assert list(MODEL_NAMES) == list(style.MODEL_ORDER) == PAPER_ORDER
    assert list(EvalConfig().models) == ALL.split(",") == PAPER_ORDER
    assert style.MODEL_LABEL == {n: f.label for n, f in FAMILIES.items()}
    assert _ALIASES == {a: n for n, f in FAMILIES.items() for a in f.aliases}
    assert {n: c.__name__ for n, c in nets.FEATURES.items()} == {
        n: f.features for n, f in FAMILIES.items()}
    for name, fam in FAMILIES.items():
        cfg = model_config(name)
        assert cfg.family == name                      # configs/models/<name>.yaml
        assert cfg.sequence is fam.sequence is nets.FEATURES[name].sequence


def test_cli_help_lists_the_families():
    from emgdz.cli.app import app

    out = CliRunner().invoke(app, ["train", "--help"], env={"COLUMNS": "200"}).output
    assert names_text() in out


@pytest.mark.parametrize("name", PAPER_ORDER)
def test_stage1_flag_matches_the_network(name):
    """Stage 1 runs exactly for the families whose h has parameters."""
    with torch.device("meta"):
        net = build_net(model_config(name), 8, 2)
    assert FAMILIES[name].stage1 is any(p.requires_grad for p in net.features.parameters())


class _Doubled(families._Linear):
    """A fake family: numpy h(x) = [2 x, 1]; the MVLR network, standardised, stage 1
    trained (the head only)."""

    def numpy_features(self, w, x):
        return 2.0 * x


@pytest.fixture
def fake(monkeypatch):
    fam = _Doubled("fake", "Fake", "MVLRFeatures", aliases=("phony",), sequence=False,
                   standardise=True)
    monkeypatch.setitem(FAMILIES, "fake", fam)
    return fam


def test_a_registered_family_is_looked_up_everywhere(fake, monkeypatch):
    assert family("PHONY") is fake
    assert ModelConfig(family="fake").sequence is False
    assert not ModelConfig(family="nosuch").sequence
    monkeypatch.setitem(FAMILIES, "fake", replace(fake, sequence=True))
    assert ModelConfig(family="fake").sequence is True
    monkeypatch.setitem(FAMILIES, "fake", fake)
    x_mean, x_std, coef = np.zeros(3), np.ones(3), np.eye(4, 2)
    p = NumpyPredictor("fake", {}, x_mean, x_std, coef)
    np.testing.assert_array_equal(p.features(np.array([1.0, 2.0, 3.0])), [2, 4, 6, 1])
    assert p.predict_block(np.zeros((2, 3))) is None           # no 4HNN fast path


def test_training_reads_the_flags_of_the_registry(fake, monkeypatch):
    rng = np.random.default_rng(0)
    X = rng.random((200, 3)) + 1.0
    Y = X @ rng.normal(size=(3, 2))
    kw = dict(muscles=list("abc"), joints=["s", "e"], fs=100.0, n_val=50)
    mv = fit_arrays(X, Y, model=model_config("mvlr", max_epochs=2), **kw)
    fk = fit_arrays(X, Y, model=replace(model_config("mvlr", max_epochs=2), family="fake"),
                    **kw)
    assert type(fk.net.features) is nets.MVLRFeatures
    np.testing.assert_array_equal(mv.x_mean, 0.0)             # MVLR: MVC units
    np.testing.assert_allclose(fk.x_mean, X.mean(axis=0))     # fake: standardised
    assert mv.info["epochs"] == 0 < fk.info["epochs"]         # stage 1 follows the flag
    monkeypatch.setitem(FAMILIES, "fake", replace(fake, stage1=False, standardise=False))
    again = fit_arrays(X, Y, model=replace(model_config("mvlr", max_epochs=2), family="fake"),
                       **kw)
    np.testing.assert_array_equal(again.coef, mv.coef)


def test_the_registry_sits_low_and_needs_no_torch():
    src = Path(families.__file__).read_text()
    imported = {n.module for n in ast.walk(ast.parse(src)) if isinstance(n, ast.ImportFrom)}
    imported |= {a.name for n in ast.walk(ast.parse(src)) if isinstance(n, ast.Import)
                 for a in n.names}
    emgdz = {m for m in imported if m and m.startswith("emgdz")}
    assert emgdz <= {"emgdz._core.validation", "emgdz.models.numpy_ops"}
    code = ("import sys, emgdz.models, emgdz.models.families, emgdz.plots.style, "
            "emgdz.cli.app; print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"


def test_family_is_frozen():
    with pytest.raises(AttributeError):
        FAMILIES["4hnn"].label = "x"  # type: ignore[misc]
    assert isinstance(FAMILIES["4hnn"], Family)
