"""Issue 26: every reader as strict as the CSV reader (table-driven; each case is a bad
input that was silently accepted or raised a traceback before)."""

import json
import time
import warnings

import numpy as np
import pytest
import yaml
from scipy import io
from typer.testing import CliRunner

from emgdz._core.errors import EMGFileError
from emgdz.cli.app import app
from emgdz.data import load
from emgdz.data.formats.bids import _read_json as read_bids_json
from emgdz.data.formats.c3d import read_c3d
from emgdz.data.formats.edf import read_edf
from emgdz.data.formats.matlab import read_mat
from emgdz.data.formats.opensim import read_opensim
from emgdz.data.mapping import parse_mapping
from emgdz.data.signals import Signals
from emgdz.models.checkpoint import CheckpointError, read_meta
from tests.conftest import make_public_layout

runner = CliRunner()
N = 300


def _sto(path, in_degrees: str, values) -> None:
    rows = [f"{i / 100:g}\t{v:.10g}" for i, v in enumerate(values)]
    path.write_text("\n".join(["ik", f"inDegrees={in_degrees}", "endheader",
                               "time\telbow_flexion", *rows]) + "\n")


def _edf_sto(root, in_degrees: str, angle_values) -> dict:
    """A one-trial EDF + OpenSim dataset; the .mot holds ``angle_values``."""
    edfio = pytest.importorskip("edfio")
    (root / "S1").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    sig = [edfio.EdfSignal(rng.standard_normal(N * 20) * 100, 2000.0, label=m,
                           physical_dimension="uV") for m in ("BRD", "BRA")]
    edfio.Edf(sig, data_record_duration=1.0).write(root / "S1" / "T0_emg.edf")
    _sto(root / "S1" / "T0_ik.mot", in_degrees, angle_values)
    t = np.arange(N) / 100
    (root / "S1" / "T0_id.sto").write_text("\n".join(
        ["id", "inDegrees=no", "endheader", "time\telbow_flexion_moment",
         *[f"{ti:g}\t{np.sin(ti):.10g}" for ti in t]]) + "\n")
    return {"emg": {"channels": ["BRD", "BRA"], "kind": "raw", "mvc": "none"},
            "joints": {"elbow_flexion": {"angle": "elbow_flexion",
                                         "torque": "elbow_flexion_moment"}},
            "files": {"emg": "{subject}/{trial}_emg.edf", "angle": "{subject}/{trial}_ik.mot",
                      "torque": "{subject}/{trial}_id.sto"}}


DEGREES = 12.9 + 89.35 * (1 - np.cos(np.arange(N) / 50)) / 2  # 12.9 ... 102.25


@pytest.mark.parametrize(("header", "values", "error"), [
    ("no", DEGREES, r"T0_ik.mot: .*'elbow_flexion'.*outside the plausible range .*the file "
                    r"may be in degrees"),
    ("yes", DEGREES * 10, r"T0_ik.mot: .*'elbow_flexion'.*outside the plausible range"),
    ("no", np.deg2rad(DEGREES), None),  # radians, declared radians: read as before
    ("yes", DEGREES, None),
])
def test_opensim_angles_checked_whatever_the_header_says(tmp_path, header, values, error):
    m = parse_mapping(_edf_sto(tmp_path, header, values))
    if error is None:
        tr = load(tmp_path, "edf", m).trials()[0]
        assert np.abs(tr.q).max() < 2 * np.pi
        return
    with pytest.raises(EMGFileError, match=error):
        load(tmp_path, "edf", m)


def test_opensim_degrees_as_radians_is_one_line_exit_1_in_data_check(tmp_path):
    m = _edf_sto(tmp_path / "d", "no", DEGREES)
    mp = tmp_path / "m.yaml"
    mp.write_text(yaml.safe_dump(m, sort_keys=False))
    res = runner.invoke(app, ["-q", "data", "check", str(tmp_path / "d"), "--mapping", str(mp)])
    assert res.exit_code == 1 and "\n" not in res.stderr.strip()
    assert res.stderr.startswith("error: ") and "may be in degrees" in res.stderr


def _c3d(path, n_frames=600):
    ezc3d = pytest.importorskip("ezc3d")
    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("A", "B")
    p = np.zeros((4, 2, n_frames))
    p[3] = 1.0
    p[0] = np.random.default_rng(0).random((2, n_frames))
    c["data"]["points"] = p
    c["parameters"]["ANALOG"]["RATE"]["value"] = [2000.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = ("E1", "E2")
    c["data"]["analogs"] = np.random.default_rng(1).random((1, 2, n_frames * 20))
    c.write(str(path))
    return path


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.99])
def test_truncated_c3d_is_refused(tmp_path, keep):
    full = _c3d(tmp_path / "full.c3d")
    groups = read_c3d(full)
    assert [g.data.shape for g in groups] == [(12000, 2), (600, 6)]  # 6 s
    raw = full.read_bytes()
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(raw[:int(len(raw) * keep)])
    with pytest.raises(EMGFileError, match=r"cut.c3d: is truncated: \d+ bytes, but its "
                                           r"header's frames need \d+"):
        read_c3d(cut)


@pytest.mark.parametrize("suffix", [".edf", ".bdf"])
@pytest.mark.parametrize("keep", [0.5, 0.9])
def test_truncated_edf_is_refused(tmp_path, keep, suffix):
    edfio = pytest.importorskip("edfio")
    sig_cls, file_cls = ((edfio.BdfSignal, edfio.Bdf) if suffix == ".bdf"
                         else (edfio.EdfSignal, edfio.Edf))
    sig = [sig_cls(np.random.default_rng(0).standard_normal(6000), 1000.0, label="a",
                   physical_dimension="uV")]
    edf = file_cls(sig, data_record_duration=1.0)
    full = tmp_path / f"full{suffix}"
    edf.write(full)
    (g,) = read_edf(full)
    assert g.data.shape == (6000, 1)  # 6 s
    raw = full.read_bytes()
    cut = tmp_path / f"cut{suffix}"
    cut.write_bytes(raw[:int(len(raw) * keep)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(EMGFileError, match=rf"cut{suffix}: is truncated: its header "
                                               r"declares 6 data records, the file holds \d"):
            read_edf(cut)


def _mat(path, emg: dict) -> None:
    io.savemat(path, {"emg": emg})


@pytest.mark.parametrize(("emg", "error"), [
    ({"data": np.ones((50, 2)) * (1 + 2j), "labels": np.array(["a", "b"], dtype=object),
      "fs": 100.0}, r"emg.data is complex"),
    ({"data": np.ones((50, 2)), "labels": np.array(["a", "b"], dtype=object),
      "fs": 1 + 1j}, r"emg.fs is complex"),
    ({"data": np.array(["ab", "cd"]), "labels": np.array(["a"], dtype=object),
      "fs": 100.0}, r"emg.data is non-numeric"),
    ({"data": np.ones((50, 2)), "labels": np.array(["a", "b"], dtype=object), "fs": 0.0},
     r"emg.fs = 0.0 Hz must be finite and > 0"),
    ({"data": np.ones((50, 2)), "labels": np.array(["a", "b"], dtype=object), "fs": -5.0},
     r"emg.fs = -5.0 Hz must be finite and > 0"),
    ({"data": np.ones((50, 2)), "labels": np.array(["a", "b"], dtype=object),
      "fs": np.inf}, r"emg.fs = inf Hz must be finite and > 0"),
    ({"x": np.ones((50, 2)), "fs": 0.0}, r"emg.fs = 0.0 Hz must be finite and > 0"),
    ({"x": np.ones((50, 2)), "fs": np.nan}, r"emg.fs = nan Hz must be finite and > 0"),
])
def test_bad_mat_arrays_and_rates_are_refused(tmp_path, emg, error):
    p = tmp_path / "T0.mat"
    _mat(p, emg)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning: refused, not dropped
        with pytest.raises(EMGFileError, match=r"T0.mat: " + error):
            read_mat(p)


@pytest.mark.parametrize("fs", [0.0, -1.0, np.inf, np.nan, np.float64(0.0)])
def test_every_reader_s_rate_must_be_finite_and_positive(tmp_path, fs):
    with pytest.raises(EMGFileError, match=r"rec.c3d: analog: sampling rate fs = \S+ Hz "
                                           r"must be finite and > 0"):
        Signals(tmp_path / "rec.c3d", ("a",), np.ones(10), fs=fs, group="analog")


def test_valid_mat_reads_as_before(tmp_path):
    p = tmp_path / "T0.mat"
    io.savemat(p, {"emg": {"data": np.arange(100.0).reshape(50, 2),
                           "labels": np.array(["a", "b"], dtype=object), "fs": 100.0},
                   "spectrum": np.ones(50) * 1j})
    (g,) = read_mat(p)  # a bare complex array elsewhere is skipped, as before
    assert g.fs == 100.0 and g.labels == ("a", "b") and g.data.shape == (50, 2)


def test_mat_fs_zero_is_one_line_in_data_check(tmp_path):
    (tmp_path / "d" / "S1").mkdir(parents=True)
    io.savemat(tmp_path / "d" / "S1" / "T0.mat", {
        "emg": {"data": np.ones((50, 2)), "labels": np.array(["a", "b"], dtype=object),
                "fs": 0.0},
        "kin": {"data": np.zeros((50, 2)), "labels": np.array(["q", "t"], dtype=object),
                "fs": 100.0, "units": np.array(["rad", "N.m"], dtype=object)}})
    mp = tmp_path / "m.yaml"
    mp.write_text(yaml.safe_dump({"emg": {"channels": ["a", "b"], "kind": "envelope"},
                                  "joints": {"elbow_flexion": {"angle": "q", "torque": "t"}}}))
    res = runner.invoke(app, ["-q", "data", "check", str(tmp_path / "d"), "--mapping", str(mp),
                              "--format", "mat"])
    assert res.exit_code == 1 and "\n" not in res.stderr.strip(), res.output
    assert "ZeroDivision" not in res.output and "must be finite and > 0" in res.stderr


@pytest.mark.parametrize(("name", "reader"), [
    ("big.sto", read_opensim), ("big.mot", read_opensim), ("big.edf", read_edf),
    ("big.bdf", read_edf), ("big.c3d", read_c3d), ("big.mat", read_mat),
    ("sub-S1_emg.json", read_bids_json),
])
def test_600_mb_inputs_are_refused_fast_with_the_size(tmp_path, name, reader):
    p = tmp_path / name
    with open(p, "wb") as f:
        f.truncate(600 * 2**20)  # sparse: costs no disk
    t0 = time.perf_counter()
    with pytest.raises(EMGFileError, match=rf"{name}: is 600.0 MiB, above the reader's "
                                           r"limit of 512.0 MiB"):
        reader(p)
    assert time.perf_counter() - t0 < 2.0


def _deep(n=100_000) -> str:
    return "[" * n + "]" * n


def test_deeply_nested_model_json_is_one_line(tmp_path):
    p = tmp_path / "model.json"
    p.write_text(_deep())
    with pytest.raises(CheckpointError, match=r"model.json.*nested too deeply"):
        read_meta(p)


def test_deeply_nested_bids_sidecar_is_one_line(tmp_path):
    p = tmp_path / "sub-S1_emg.json"
    p.write_text(_deep())
    with pytest.raises(EMGFileError, match=r"sub-S1_emg.json: invalid JSON \(nested too "):
        read_bids_json(p)


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_truncated_mat_is_refused(tmp_path, version):
    """A guard (scipy and h5py already fail on a cut file): one line naming the file."""
    p = tmp_path / "T0.mat"
    data = {"data": np.ones((5000, 2)), "labels": np.array(["a", "b"], dtype=object),
            "fs": 100.0}
    if version == "5":
        _mat(p, data)
    else:
        h5py = pytest.importorskip("h5py")
        with h5py.File(p, "w", userblock_size=512) as f:
            f.create_dataset("x", data=np.ones((2, 5000)))
        with open(p, "r+b") as fh:
            fh.write(b"MATLAB 7.3 MAT-file".ljust(116))
    raw = p.read_bytes()
    p.write_bytes(raw[:len(raw) // 2])
    with pytest.raises(EMGFileError, match=r"T0.mat: cannot be read as (a MATLAB file|"
                                           r"MATLAB v7.3)"):
        read_mat(p)


def test_deeply_nested_subject_json_is_one_line(tmp_path):
    make_public_layout(tmp_path / "q", n_subjects=1, n_trials=1, n=100)
    (side,) = (tmp_path / "q").rglob("S1.json")
    side.write_text('{"a": ' + _deep() + "}")
    res = runner.invoke(app, ["-q", "data", "check", str(tmp_path / "q")])
    assert res.exit_code == 1 and "\n" not in res.stderr.strip(), res.output
    assert "S1.json" in res.stderr and "nested too deeply" in res.stderr
    assert "RecursionError" not in res.output
    json.loads(json.dumps({"ok": 1}))  # the json module itself is untouched
