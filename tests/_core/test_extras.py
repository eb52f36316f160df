"""Optional extras: a missing one is one line naming it, at the library and the CLI."""

import pytest
from typer.testing import CliRunner

from emgdz._core.extras import EXTRAS, MissingExtraError, require


def test_require_names_the_extra():
    with pytest.raises(MissingExtraError) as info:
        require("emgdz_no_such_module", "live")
    assert str(info.value) == ("emgdz_no_such_module is not installed: this feature needs the "
                               "'live' extra (pip install 'emgdz[live]')")
    assert isinstance(info.value, ImportError)
    assert set(EXTRAS) >= {"export", "sklearn", "slurm", "live"}


def _hide(monkeypatch, module: str) -> None:
    """Make ``module`` look uninstalled to :func:`emgdz._core.extras.require`."""
    import types

    import emgdz._core.extras as ex

    real = ex.importlib.import_module

    def fake(name, *a):
        if name == module:
            raise ImportError(f"No module named {name!r}")
        return real(name, *a)

    monkeypatch.setattr(ex, "importlib", types.SimpleNamespace(import_module=fake))


@pytest.mark.parametrize("args, module, extra", [
    (["simulate", "stream", "--duration", "1"], "pylsl", "live"),
    (["export", "--run", "RUN", "out.onnx"], "onnx", "export"),
])
def test_cli_missing_extra_is_one_line(args, module, extra, monkeypatch, tmp_path):
    from emgdz.cli.app import app

    _hide(monkeypatch, module)
    if args[0] == "export":
        from emgdz.models import model_config, train_model
        from tests.models.test_train import synthetic_trials

        train_model(synthetic_trials()[:2], model=model_config("mvlr", max_epochs=2)).save(
            tmp_path / "run")
        (tmp_path / "run" / "done").write_text("ok\n")      # a finished run (export checks)
        args = ["export", "--run", str(tmp_path / "run"), str(tmp_path / "out.onnx")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 1
    assert res.output.strip() == (f"error: {module} is not installed: this feature needs the "
                                  f"'{extra}' extra (pip install 'emgdz[{extra}]')")


@pytest.mark.parametrize("module, shown", [("mujoco", "mujoco"), ("myo_sim", "myo-sim")])
def test_cli_body_without_the_mujoco_extra_is_one_line(module, shown, monkeypatch, tmp_path):
    from emgdz.cli.app import app

    _hide(monkeypatch, module)
    res = CliRunner().invoke(app, ["evaluate", "assistance", "--quick", "--body", "myoarm",
                                   "--out", str(tmp_path)])
    assert res.exit_code == 1
    assert res.output.strip() == (f"error: --body myoarm needs the optional package "
                                  f"'{shown}': pip install 'emgdz[mujoco]'")
    assert not any(tmp_path.iterdir())                    # nothing written


def test_core_import_stays_light():
    import subprocess
    import sys

    code = ("import sys, emgdz, emgdz.models, emgdz.control.realtime, emgdz.live, "
            "emgdz.experiments.sweep, emgdz.cli.app; "
            "print(sorted(m for m in ('pylsl', 'onnx', 'onnxruntime', 'submitit', 'mapie') "
            "if m in sys.modules), 'mujoco' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[] False"
