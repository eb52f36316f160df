"""ONNX export: onnxruntime agrees with torch and with the numpy real-time path to 1e-5 for
all five families, dead-zone included; the metadata carries the controller's contract."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from emgdz._core.io import DONE
from emgdz.control import DeadZone
from emgdz.models import MODEL_NAMES, model_config, train_model
from emgdz.models.windows import make_inputs
from tests.models.test_train import FAST, synthetic_trials

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")

from emgdz.models.onnx_export import OnnxPredictor, export_onnx  # noqa: E402


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_onnx_matches_torch_and_numpy(name, tmp_path):
    trials = synthetic_trials()
    m = train_model(trials[:2], model=model_config(name, **FAST), random_state=0)
    path = export_onnx(m, tmp_path / f"{name}.onnx")
    ort = OnnxPredictor(path)
    X, _ = make_inputs(trials[2].emg, delay=m.delay, window=m.window,
                       sequence=m.config.sequence)
    X = X[::7][:80]                                   # batch > 1 (dynamic batch axis)
    tau_hat, tau_r = ort.run(X)
    assert tau_hat.shape == tau_r.shape == (X.shape[0], 2)
    torch_hat = m.features(X) @ m.coef                # the torch model (float32 features)
    npm = m.numpy_predictor()                         # the numpy real-time path
    numpy_hat = np.stack([npm.predict(x) for x in X])
    dz = DeadZone(m.t_dz)
    np.testing.assert_allclose(tau_hat, torch_hat, rtol=0, atol=1e-5)
    np.testing.assert_allclose(tau_hat, numpy_hat, rtol=0, atol=1e-5)
    np.testing.assert_allclose(tau_r, dz(torch_hat), rtol=0, atol=1e-5)
    np.testing.assert_allclose(tau_r, dz(numpy_hat), rtol=0, atol=1e-5)
    # the dead-zone ops on both sides of a threshold inside the estimate's range
    t_mid = np.median(np.abs(torch_hat), axis=0)
    mid = OnnxPredictor(export_onnx(m, tmp_path / "mid.onnx", t_dz=t_mid))
    _, mid_r = mid.run(X)
    np.testing.assert_allclose(mid_r, DeadZone(t_mid)(numpy_hat), rtol=0, atol=1e-5)
    inside = np.abs(torch_hat) < t_mid - 1e-4
    assert inside.any() and (~inside).any() and (mid_r[inside] == 0).all()
    assert (mid_r[~inside] != 0).any()
    assert "user-set" in mid.metadata["threshold_rule"]
    # one sample at a time (the controller's call) equals the batch
    one_hat, _ = ort.run(X[:1])
    np.testing.assert_allclose(one_hat, tau_hat[:1], rtol=0, atol=1e-9)
    md = ort.metadata
    assert md["family"] == name and md["muscles"] == list(m.muscles)
    assert md["joints"] == list(m.joints) and md["fs_hz"] == m.fs
    assert md["delay_samples"] == m.delay and md["window_samples"] == m.window
    np.testing.assert_allclose(md["t_dz"], m.t_dz, rtol=1e-15)
    assert md["envelope"]["band"] == [20.0, 450.0] and md["envelope"]["mvc_normalised"]
    assert md["input_shape"][1:] == list(X.shape[1:])
    with pytest.raises(ValueError, match="emg_envelope must have shape"):
        ort.run(X[:, ..., :7])


def test_cli_export(tmp_path):
    from emgdz.cli.app import app
    from emgdz.models import TrainedModel

    m = train_model(synthetic_trials()[:2], model=model_config("mvlr", **FAST))
    m.save(tmp_path / "run")
    runner = CliRunner()
    res = runner.invoke(app, ["export", "--run", str(tmp_path / "run"), str(tmp_path / "m.onnx")])
    assert res.exit_code == 1 and "no 'done' marker" in res.stderr   # predict refuses it too
    (tmp_path / "run" / DONE).write_text("{}\n")                     # a complete run
    res = runner.invoke(app, ["export", "--run", str(tmp_path / "run"), "--format", "onnx",
                              str(tmp_path / "m.onnx"), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    np.testing.assert_allclose(doc["t_dz"], TrainedModel.load(tmp_path / "run").t_dz)
    assert OnnxPredictor(tmp_path / "m.onnx").metadata["family"] == "mvlr"
    res = runner.invoke(app, ["export", "--run", str(tmp_path / "run"), "--format", "tflite",
                              str(tmp_path / "x.onnx")])
    assert res.exit_code == 1 and "--format ('tflite') must be one of ['onnx']" in res.output
    assert not (tmp_path / "x.onnx").exists()
    res = runner.invoke(app, ["export", "--run", str(tmp_path / "nope"), str(tmp_path / "y")])
    assert res.exit_code == 1 and "is not a run folder" in res.output


def test_metadata_names_the_envelope_kind_and_threshold_rule():
    """A controller must know which envelopes the model needs and which rule set T_dz: a
    zero-phase model is marked as such (not computable online); another rule is named."""
    import json

    from emgdz.models.onnx_export import onnx_metadata

    trials = synthetic_trials()
    zp = train_model(trials[:2], model=model_config("mvlr", **FAST), envelope="zero-phase")
    meta = {k: json.loads(v) if v[:1] in "[{" else v for k, v in onnx_metadata(zp).items()}
    assert meta["envelope"]["kind"] == "zero-phase" and meta["envelope"]["causal"] is False
    assert "NOT computable online" in meta["envelope"]["chain"]
    c = train_model(trials[:2], model=model_config("mvlr", **FAST))
    assert json.loads(onnx_metadata(c)["envelope"])["causal"] is True
    assert onnx_metadata(c)["threshold_rule"].startswith("T_dz = 2 L_B*")
    c.set_threshold("conformal", 0.9, calibration_trials=[trials[2]])
    assert "'conformal' at level 0.9" in onnx_metadata(c)["threshold_rule"]
