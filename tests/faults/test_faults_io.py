"""Fault injection, input and output half of issue 9.

``test_refused`` is one table: each case damages a copy of a tiny simulated cohort (or its
trained run, or the output path), runs the CLI, and asserts exit code 1, one line on stderr
naming the file or field, no traceback, and nothing written or changed anywhere under the
test folder. The tests after it show the correct handling of the other cases (a BOM, hidden
folders, the umask, fsync, concurrent writers, killed runs, stale temporaries).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import logging
import multiprocessing as mp
import os
import platform
import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from emgdz._core.io import atomic_write_text, require_complete
from emgdz.cli.app import app
from emgdz.data import EMGFileError, load_quesada
from emgdz.data.csvio import ReadLimits, read_numeric_csv
from emgdz.runs import RunDir

runner = CliRunner()
T0 = Path("S1") / "MJ" / "T0"


# ----------------------------------------------------------------------------- fixtures
@dataclass
class Ctx:
    tmp: Path
    data: Path
    run: Path

    @property
    def t0(self) -> Path:
        return self.data / T0


def _tree(root: Path) -> dict[str, str]:
    """Every path under ``root`` with a digest of its contents (size only above 8 MiB)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_dir():
            out[rel] = "dir"
        elif p.stat().st_size > 8 * 2**20:
            out[rel] = f"size {p.stat().st_size}"
        else:
            out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _edit_cell(path: Path, column: str, row: int, value: str) -> None:
    lines = path.read_text().splitlines()
    hdr = lines[0].split(",")
    cells = lines[row + 1].split(",")
    cells[hdr.index(column)] = value
    lines[row + 1] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def _edit_header(path: Path, fn: Callable[[str], str]) -> None:
    lines = path.read_text().splitlines()
    lines[0] = fn(lines[0])
    path.write_text("\n".join(lines) + "\n")


def _shift_time(path: Path, fn: Callable[[np.ndarray], np.ndarray]) -> None:
    lines = path.read_text().splitlines()
    t = np.array([float(ln.split(",", 1)[0]) for ln in lines[1:]])
    new = fn(t)
    lines[1:] = [f"{v:.10g}," + ln.split(",", 1)[1] for v, ln in zip(new, lines[1:],
                                                                    strict=True)]
    path.write_text("\n".join(lines) + "\n")


def _add_column(path: Path, name: str) -> None:
    lines = path.read_text().splitlines()
    lines = [lines[0] + f",{name}"] + [ln + ",0.1" for ln in lines[1:]]
    path.write_text("\n".join(lines) + "\n")


def _insert_line(path: Path, index: int, text: str) -> None:
    lines = path.read_text().splitlines()
    lines.insert(index, text)
    path.write_text("\n".join(lines) + "\n")


def _write_bytes_at_row(path: Path, row: int, raw: bytes) -> None:
    lines = path.read_bytes().splitlines()
    lines[row + 1] = raw
    path.write_bytes(b"\n".join(lines) + b"\n")


def _sparse(path: Path, size: int) -> None:
    with open(path, "wb") as fh:
        fh.truncate(size)


def _lock_by_live_process(c: Ctx) -> None:
    (c.tmp / ".new.lock").write_text(f"{os.getpid()} {platform.node()}\n")


def _strip_run(c: Ctx, keep: tuple[str, ...]) -> None:
    for p in list(c.run.iterdir()):
        if p.name not in keep:
            shutil.rmtree(p) if p.is_dir() else p.unlink()


CHECK = ["data", "check"]


@dataclass
class Case:
    name: str
    argv: Callable[[Ctx], list[str]]
    needle: str                                # regex the one error line must match
    setup: Callable[[Ctx], object] = lambda c: None
    env: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        return self.name


def _check(c: Ctx) -> list[str]:
    return [*CHECK, str(c.data)]


def _train(c: Ctx, *extra: str) -> list[str]:
    return ["train", "--data", str(c.data), "--subject", "S1", "--model", "mvlr",
            "--train-trials", "3", *extra]


def _predict(c: Ctx, out: Path | str, *extra: str) -> list[str]:
    return ["predict", "--run", str(c.run), "--data", str(c.data), "--out", str(out), *extra]


def _cohort(out: Path, *extra: str) -> list[str]:
    return ["simulate", "cohort", "--subjects", "1", "--trials", "1", "--duration", "2",
            "--jobs", "1", "--out", str(out), *extra]


CASES = [
    # ---- reader: header and columns
    Case("duplicated_column", _check, r"emgFilt\.csv: duplicated column\(s\) \['BRD'\]",
         lambda c: _edit_header(c.t0 / "emgFilt.csv", lambda h: h.replace("DELTMed", "BRD"))),
    Case("quoted_header_unbalanced", _check, r"emgFilt\.csv: header has unbalanced quotes",
         lambda c: _edit_header(c.t0 / "emgFilt.csv", lambda h: '"' + h)),
    Case("quoted_header_embedded_comma", _check,
         r"humanPositions\.csv: header field 'TI,ME' holds a quote, comma",
         lambda c: _edit_header(c.t0 / "humanPositions.csv",
                                lambda h: h.replace("TIME", '"TI,ME"'))),
    Case("velocity_alias_ambiguous", _check,
         r"humanVelocities\.csv: columns \['shoulder_elv', 'dshoulder_elv'\] are alternative",
         lambda c: _add_column(c.t0 / "humanVelocities.csv", "dshoulder_elv")),
    Case("missing_column", _check, r"muscleTorque\.csv: missing required column 'elbow_",
         lambda c: _edit_header(c.t0 / "muscleTorque.csv",
                                lambda h: h.replace("elbow_flexion", "elbow"))),
    Case("not_utf8", _check, r"emgFilt\.csv: is not UTF-8 text",
         lambda c: _write_bytes_at_row(c.t0 / "emgFilt.csv", 4, b"\xff\xfe,1,2,3,4,5,6,7,8")),
    Case("blank_line_inside", _check, r"emgFilt\.csv: line 5 is empty inside the data",
         lambda c: _insert_line(c.t0 / "emgFilt.csv", 4, "")),
    # ---- reader: TIME grids across the files of one trial
    Case("time_shifted_half_second", _check,
         r"T0: TIME grids disagree: muscleTorque\.csv starts at 0\.5 s, emgFilt\.csv at 0 s",
         lambda c: _shift_time(c.t0 / "muscleTorque.csv", lambda t: t + 0.5)),
    Case("time_other_rate", _check,
         r"T0: TIME grids disagree: humanVelocities\.csv is sampled at 50 Hz, emgFilt\.csv "
         r"at 100 Hz", lambda c: _shift_time(c.t0 / "humanVelocities.csv", lambda t: 2 * t)),
    Case("time_shifted_one_sample", _check,
         r"T0: TIME grids disagree: humanPositions\.csv starts at 0\.01 s",
         lambda c: _shift_time(c.t0 / "humanPositions.csv", lambda t: t + 0.01)),
    Case("lengths_differ", _check, r"T0: files have different lengths .*muscleTorque\.csv 150",
         lambda c: (c.t0 / "muscleTorque.csv").write_text(
             "\n".join((c.t0 / "muscleTorque.csv").read_text().splitlines()[:151]) + "\n")),
    # ---- reader: plausibility per channel kind
    Case("envelope_not_mvc_normalised", _check,
         r"emgFilt\.csv: column 'BRD' line 7: value -100 is outside the plausible range "
         r"\[-0\.5, 5\] of EMG envelopes",
         lambda c: _edit_cell(c.t0 / "emgFilt.csv", "BRD", 5, "-100")),
    Case("torque_1e300", _check,
         r"muscleTorque\.csv: column 'elbow_flexion' line 5: value 1e\+300 is outside .*"
         r"\[-500, 500\] of joint torques",
         lambda c: _edit_cell(c.t0 / "muscleTorque.csv", "elbow_flexion", 3, "1e300")),
    Case("angle_beyond_2pi", _check,
         r"humanPositions\.csv: column 'shoulder_elv' line 2: value 7 is outside",
         lambda c: _edit_cell(c.t0 / "humanPositions.csv", "shoulder_elv", 0, "7")),
    Case("velocity_1e6", _check, r"humanVelocities\.csv: column 'elbow_flexion' line 12",
         lambda c: _edit_cell(c.t0 / "humanVelocities.csv", "elbow_flexion", 10, "1e6")),
    Case("overflow_to_inf", _check, r"emgFilt\.csv: column 'BRA' has 1 NaN/inf",
         lambda c: _edit_cell(c.t0 / "emgFilt.csv", "BRA", 9, "1e400")),
    Case("raw_emg_in_train_file_1e300_mvc", _check,
         r"emgMVCElbow\.csv: column 'BRD' line 3: value 1e\+300",
         lambda c: _edit_cell(c.data / "S1" / "MVC" / "emgMVCElbow.csv", "BRD", 1, "1e300")),
    # ---- reader: size, names
    Case("file_above_size_limit", _check,
         r"MVC/emgMVCElbow\.csv: is \d+\.\d MiB, above the reader's limit of 0\.5 MiB",
         env={"EMGDZ_MAX_FILE_MB": "0.5"}),
    Case("sparse_2gb_file", _check,
         r"T0/emgRaw\.csv: is 2048\.0 MiB, above the reader's limit of 512\.0 MiB",
         lambda c: _sparse(c.t0 / "emgRaw.csv", 2 * 2**30)),
    Case("protocol_is_a_path", lambda c: [*_check(c), "--protocol", "../../.."],
         r"protocol \('\.\./\.\./\.\.'\) must be a folder name"),
    Case("train_protocol_is_a_path",
         lambda c: _train(c, "--protocol", "../S1", "--out", str(c.tmp / "runs")),
         r"protocol \('\.\./S1'\) must be a folder name"),
    Case("predict_protocol_is_a_path",
         lambda c: _predict(c, c.tmp / "p.csv", "--protocol", "MJ,../../etc"),
         r"protocol \('\.\./\.\./etc'\) must be a folder name"),
    Case("size_limit_not_finite", _check, r"EMGDZ_MAX_FILE_MB \('inf'\) must be a positive "
         r"finite number", env={"EMGDZ_MAX_FILE_MB": "inf"}),
    Case("protocol_missing", lambda c: [*_check(c), "--protocol", "SJ"],
         r"S1/SJ: protocol folder 'SJ' is missing"),
    Case("subject_is_a_path", lambda c: _train(c, "--subject", "../S1", "--out",
                                               str(c.tmp / "runs")),
         r"subject \('\.\./S1'\) must be a folder name"),
    Case("plot_subject_is_a_path", lambda c: ["simulate", "plot", str(c.data), "--subject",
                                              "../..", "--out", str(c.tmp / "p.png")],
         r"subject \('\.\./\.\.'\) must be a folder name"),
    # ---- outputs
    Case("predict_out_is_an_input_file",
         lambda c: _predict(c, c.t0 / "emgFilt.csv"), r"--out \(.*emgFilt\.csv\) is inside "
         r"the input"),
    Case("predict_out_is_the_checkpoint", lambda c: _predict(c, c.run / "model.json"),
         r"--out \(.*model\.json\) is the input file"),
    Case("train_out_inside_dataset",
         lambda c: _train(c, "--out", str(c.data / "S1" / "MJ")),
         r"--out \(.*S1/MJ\) is inside the input"),
    Case("evaluate_out_inside_dataset",
         lambda c: ["evaluate", "guarantee", "--data", str(c.data), "--models", "mvlr",
                    "--out", str(c.data / "S1")], r"--out \(.*S1\) is inside the input"),
    Case("evaluate_bad_dataset", lambda c: ["evaluate", "guarantee", "--data", str(c.data),
                                            "--models", "mvlr", "--out", str(c.tmp / "runs")],
         r"emgFilt\.csv: duplicated column\(s\) \['BRD'\]",
         lambda c: _edit_header(c.t0 / "emgFilt.csv", lambda h: h.replace("DELTMed", "BRD"))),
    Case("evaluate_out_is_a_file", lambda c: ["evaluate", "guarantee", "--data", str(c.data),
                                              "--out", str(c.tmp / "afile")],
         r"--out \(.*afile\) is an existing file", lambda c: (c.tmp / "afile").write_text("x")),
    Case("train_out_parent_is_a_file",
         lambda c: _train(c, "--out", str(c.tmp / "afile" / "runs")),
         r"afile is a file, not a folder", lambda c: (c.tmp / "afile").write_text("x")),
    Case("train_out_is_a_file", lambda c: _train(c, "--out", str(c.tmp / "afile")),
         r"--out \(.*afile\) is an existing file; a folder is expected",
         lambda c: (c.tmp / "afile").write_text("x")),
    Case("predict_out_is_a_folder", lambda c: _predict(c, c.tmp / "adir"),
         r"--out \(.*adir\) is a folder; a file name is expected",
         lambda c: (c.tmp / "adir").mkdir()),
    Case("predict_out_parent_is_a_file", lambda c: _predict(c, c.tmp / "afile" / "p.csv"),
         r"afile is a file, not a folder", lambda c: (c.tmp / "afile").write_text("x")),
    Case("plot_out_is_a_folder", lambda c: ["simulate", "plot", str(c.data), "--out",
                                            str(c.tmp / "adir")],
         r"--out \(.*adir\) is a folder", lambda c: (c.tmp / "adir").mkdir()),
    Case("cohort_out_not_empty", lambda c: _cohort(c.tmp / "old"),
         r"out \(.*old\) is not empty; pass --overwrite",
         lambda c: (c.tmp / "old" / "S7").mkdir(parents=True)),
    Case("cohort_overwrite_of_a_foreign_folder",
         lambda c: _cohort(c.tmp / "home", "--overwrite"),
         r"out \(.*home\) holds \['notes\.txt'\], which a simulated cohort does not",
         lambda c: (c.tmp / "home").mkdir() or (c.tmp / "home" / "notes.txt").write_text("x")),
    Case("cohort_out_is_a_file", lambda c: _cohort(c.tmp / "afile"),
         r"--out \(.*afile\) is an existing file", lambda c: (c.tmp / "afile").write_text("x")),
    Case("cohort_out_locked_by_another_writer", lambda c: _cohort(c.tmp / "new"),
         r"new: another process \(pid \d+ on .*\) is writing it \(lock .*\.new\.lock\)",
         _lock_by_live_process),
    Case("cohort_duration_inf", lambda c: _cohort(c.tmp / "new", "--duration", "inf"),
         r"duration \(inf\) must be a finite number of seconds"),
    Case("cohort_duration_nan", lambda c: _cohort(c.tmp / "new", "--duration", "nan"),
         r"duration \(nan\) must be a finite number"),
    Case("cohort_duration_negative", lambda c: _cohort(c.tmp / "new", "--duration", "-3"),
         r"duration \(-3\.0\) must be a finite number of seconds, at least 2"),
    Case("predict_run_without_done_marker", lambda c: _predict(c, c.tmp / "p.csv"),
         r"train/.*: run is incomplete: no 'done' marker",
         lambda c: (c.run / "done").unlink()),
    Case("predict_run_killed_before_model", lambda c: _predict(c, c.tmp / "p.csv"),
         r"model\.json is missing \(not a train run, or one that was interrupted",
         lambda c: _strip_run(c, ("config.yaml", "env.json", "log.txt"))),
    Case("predict_run_missing", lambda c: _predict(c, c.tmp / "nope" / "p.csv") + [],
         r"run folder does not exist", lambda c: shutil.rmtree(c.run)),
]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_refused(case: Case, cohort, trained, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(cohort, data)
    run = tmp_path / "runs" / "train" / trained.name
    shutil.copytree(trained, run)
    ctx = Ctx(tmp_path, data, run)
    case.setup(ctx)
    before = _tree(tmp_path)
    res = runner.invoke(app, ["-q", *case.argv(ctx)], env=case.env)
    assert res.exit_code == 1, (res.exit_code, res.output)
    assert "Traceback" not in res.output
    assert isinstance(res.exception, SystemExit), res.exception     # a clean exit, not a crash
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("error: ") and re.search(case.needle, lines[0]), lines[0]
    assert _tree(tmp_path) == before, "something was written or changed"


def test_case_count():
    """The table covers every input/output case of issue 9's 'Why' in this half."""
    assert len(CASES) == len({c.name for c in CASES}) >= 40


# ----------------------------------------------------------------- correct handling: reader
def _copy(cohort: Path, tmp: Path) -> Path:
    data = tmp / "data"
    shutil.copytree(cohort, data)
    return data


def test_bom_does_not_hide_time(cohort, tmp_path):
    """A 50-Hz trial whose files start with a UTF-8 BOM is read as 50 Hz (the BOM used to
    hide TIME, and the rate defaulted to 100 Hz)."""
    data = _copy(cohort, tmp_path)
    t0 = data / T0
    for f in ("emgFilt.csv", "emgCausal.csv", "humanPositions.csv", "humanVelocities.csv",
              "muscleTorque.csv", "tau_i.csv"):
        _shift_time(t0 / f, lambda t: 2 * t)
        (t0 / f).write_bytes(b"\xef\xbb\xbf" + (t0 / f).read_bytes())
    tr = load_quesada(data).subject("S1").trial("T0")
    assert tr.fs == 50.0 and tr.time[1] == pytest.approx(0.02)
    ref = load_quesada(cohort).subject("S1").trial("T0")
    np.testing.assert_array_equal(tr.emg, ref.emg)
    res = runner.invoke(app, ["-q", "data", "check", str(data), "--json"])
    assert res.exit_code == 0 and '"fs": [\n    50.0,\n    100.0\n  ]' in res.stdout


def test_fully_quoted_header_is_read(cohort, tmp_path):
    data = _copy(cohort, tmp_path)
    f = data / T0 / "emgFilt.csv"
    _edit_header(f, lambda h: ",".join(f'"{n}"' for n in h.split(",")))
    tr = load_quesada(data).subject("S1").trial("T0")
    np.testing.assert_array_equal(tr.emg, load_quesada(cohort).subject("S1").trial("T0").emg)


def test_crlf_and_trailing_commas_are_read(cohort, tmp_path):
    data = _copy(cohort, tmp_path)
    f = data / T0 / "muscleTorque.csv"
    lines = f.read_text().splitlines()
    f.write_bytes(("\r\n".join(ln + ",," for ln in lines) + "\r\n").encode())
    tr = load_quesada(data).subject("S1").trial("T0")
    np.testing.assert_array_equal(tr.tau, load_quesada(cohort).subject("S1").trial("T0").tau)


def test_hidden_and_unrelated_folders_are_ignored(cohort, tmp_path, caplog):
    data = _copy(cohort, tmp_path)
    for hidden in (data / ".ipynb_checkpoints", data / "S1" / ".ipynb_checkpoints",
                   data / "S1" / "MJ" / ".ipynb_checkpoints"):
        shutil.copytree(data / T0, hidden / "T0")
        (hidden / "T0" / "emgFilt.csv").write_text("garbage\n")
    (data / "S1" / "MJ" / "notes").mkdir()
    (data / "S1" / "MJ" / "notes" / "readme.txt").write_text("hello")
    (data / "S1" / "plots").mkdir()
    with caplog.at_level(logging.DEBUG, logger="emgdz"):
        ds = load_quesada(data, protocol="all")
    assert [t.name for t in ds.subject("S1").select(tasks="random_tracking")] == \
        ["T0", "T1", "T2", "T3"]
    msgs = " ".join(r.getMessage() for r in caplog.records if r.levelno == logging.DEBUG)
    assert "ignoring hidden folder" in msgs and ".ipynb_checkpoints" in msgs
    assert "notes" in msgs and "plots" in msgs
    res = runner.invoke(app, ["-q", "data", "check", str(data)])
    assert res.exit_code == 0, res.output


def test_chunked_reading_equals_whole_reading(cohort, tmp_path):
    f = cohort / T0 / "emgFilt.csv"
    whole = read_numeric_csv(f, ["BRD", "BRA"], kind="emg")
    small = read_numeric_csv(f, ["BRD", "BRA"], kind="emg", limits=ReadLimits(chunk_rows=7))
    for k in whole:
        np.testing.assert_array_equal(whole[k], small[k])
    bad = tmp_path / "emgFilt.csv"
    shutil.copy(f, bad)
    _edit_cell(bad, "BRA", 40, "abc")                         # in the 6th chunk of 7 rows
    with pytest.raises(EMGFileError, match=r"non-numeric value 'abc' in column 'BRA' at line 42"):
        read_numeric_csv(bad, ["BRA"], limits=ReadLimits(chunk_rows=7))
    _edit_cell(bad, "BRA", 40, "9")
    with pytest.raises(EMGFileError, match=r"column 'BRA' line 42: value 9 is outside"):
        read_numeric_csv(bad, ["BRA"], kind="emg", limits=ReadLimits(chunk_rows=7))


def test_reading_is_chunked_not_whole(tmp_path):
    """Peak memory follows the columns kept and the chunk, not the file (the old reader,
    holding the whole text, its lines and a parsed frame, peaked at 7.4x the file's size
    here; this one at about 0.3x, most of it the two float64 columns kept)."""
    import tracemalloc

    n = 40_000
    f = tmp_path / "big.csv"
    data = np.column_stack([np.arange(n) / 2000.0, np.full((n, 12), 0.123456789)])
    np.savetxt(f, data, delimiter=",", fmt="%.9g", header="TIME," + ",".join(
        f"c{i}" for i in range(12)), comments="")
    size = f.stat().st_size
    tracemalloc.start()
    cols = read_numeric_csv(f, ["c3"], kind="raw_emg", limits=ReadLimits(chunk_rows=1000))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert cols["c3"].shape == (n,) and size > 4 * 2**20
    assert peak < 0.5 * size, (peak, size)


def test_limits_are_configurable(cohort, tmp_path):
    data = _copy(cohort, tmp_path)
    _edit_cell(data / T0 / "muscleTorque.csv", "elbow_flexion", 3, "800")
    with pytest.raises(EMGFileError, match=r"value 800 is outside"):
        load_quesada(data)
    tr = load_quesada(data, limits=ReadLimits(torque=(-1e3, 1e3))).subject("S1").trial("T0")
    assert tr.tau[3, 1] == 800
    for bad in ({"emg": (1.0, 0.0)}, {"torque": (-np.inf, 1.0)}, {"max_file_bytes": 0}):
        with pytest.raises(ValueError, match="ReadLimits"):
            ReadLimits(**bad)


def test_files_a_command_does_not_need_are_warnings(cohort, tmp_path, caplog):
    """train/predict read no raw EMG and no MVC: broken ones warn, `data check` refuses."""
    data = _copy(cohort, tmp_path)
    (data / T0 / "emgRaw.csv").write_text("TIME,BRD\n0,1\n")
    _edit_header(data / "S1" / "MVC" / "emgMVCElbow.csv", lambda h: h.replace("BRD", "X"))
    with caplog.at_level(logging.WARNING, logger="emgdz"):
        ds = load_quesada(data, raw=False, mvc=False)
    assert len(ds.trials()) == 4
    warned = " ".join(r.getMessage() for r in caplog.records)
    assert "emgRaw.csv: missing required column 'BRA'" in warned
    assert "emgMVCElbow.csv: missing required column 'BRD'" in warned
    res = runner.invoke(app, ["-q", "data", "check", str(data)])
    assert res.exit_code == 1 and "missing required column" in res.stderr


# ---------------------------------------------------------------- correct handling: outputs
@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_files_honour_the_umask(umask, mode, tmp_path):
    from emgdz.sim.cohort import simulate_cohort

    old = os.umask(umask)
    try:
        p = atomic_write_text(tmp_path / "a" / "report.md", "x")
        run = RunDir.create(tmp_path / "runs", "train", command="train", subject="S1",
                            model="mvlr", config={"a": 1})
        run.write_json("metrics.json", {"x": 1})
        run.finish()
        simulate_cohort(1, 1, duration=2.0, jobs=1, out=tmp_path / "c")
    finally:
        os.umask(old)
    files = [p, *run.path.iterdir(), *(tmp_path / "c").rglob("*.csv")]
    assert len(files) > 8
    assert {f.stat().st_mode & 0o777 for f in files if f.is_file()} == {mode}


def test_atomic_writes_fsync_file_and_folder(tmp_path, monkeypatch):
    import stat

    synced = []
    real = os.fsync

    def spy(fd):
        synced.append("dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        return real(fd)

    monkeypatch.setattr(os, "fsync", spy)
    atomic_write_text(tmp_path / "x.json", "{}")
    assert synced == ["file", "dir"]
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def _make_run(root, barrier, queue):
    barrier.wait()
    run = RunDir.create(root, "train", command="train", subject="S1", model="mvlr",
                        config={"pid": os.getpid()})
    run.close()
    queue.put(str(run.path))


class _FixedClock:
    """Stands in for ``datetime`` in emgdz.runs: every process sees the same second, so
    every name collides and only the mkdir retry can keep the folders apart."""

    UTC = _dt.UTC

    class datetime(_dt.datetime):
        @classmethod
        def now(cls, tz=None):
            return _dt.datetime(2026, 1, 2, 3, 4, 5, tzinfo=tz)


@pytest.mark.parametrize("clock", ["real", "fixed"])
def test_concurrent_run_folders_are_distinct(clock, tmp_path, monkeypatch):
    import torch  # noqa: F401  (env.json asks torch: import it once here, not in 8 forks)
    import yaml

    import emgdz.runs

    if clock == "fixed":
        monkeypatch.setattr(emgdz.runs, "_dt", _FixedClock)       # inherited by the forks
    ctx = mp.get_context("fork")
    n = 8
    barrier, queue = ctx.Barrier(n), ctx.Queue()
    procs = [ctx.Process(target=_make_run, args=(tmp_path, barrier, queue)) for _ in range(n)]
    for p in procs:
        p.start()
    paths = [queue.get(timeout=60) for _ in range(n)]
    for p in procs:
        p.join(timeout=60)
        assert p.exitcode == 0
    assert len(set(paths)) == n
    names = sorted(Path(p).name for p in paths)
    assert all(re.fullmatch(r"\d{8}-\d{6}-train-S1-mvlr(-\d+)?", m) for m in names)
    if clock == "fixed":
        base = "20260102-030405-train-S1-mvlr"
        assert names == sorted([base] + [f"{base}-{i}" for i in range(1, n)])
    pids = {yaml.safe_load((Path(p) / "config.yaml").read_text())["pid"] for p in paths}
    assert len(pids) == n                          # each folder holds its own run's config


def test_resumed_run_loses_its_done_marker_until_finished(tmp_path):
    run = RunDir.create(tmp_path, "evaluate", run_id="guarantee-abc")
    run.finish()
    assert run.complete
    again = RunDir.create(tmp_path, "evaluate", run_id="guarantee-abc")
    assert again.path == run.path and not again.complete          # being rewritten
    with pytest.raises(EMGFileError, match="run is incomplete"):
        require_complete(again.path)
    again.finish()
    assert require_complete(again.path) == run.path


def test_killed_train_is_refused_by_predict(cohort, tmp_path, monkeypatch):
    """A train killed after the model was saved (before metrics.json) leaves a run without
    its done marker: recognisable as incomplete, refused by predict."""
    import emgdz.experiments.offline as offline
    from emgdz.workflows import train_run

    def killed(*a, **k):
        raise KeyboardInterrupt          # the kill lands here: nothing after runs

    import emgdz.workflows as workflows

    monkeypatch.setattr(offline, "joint_rows", killed)
    monkeypatch.setattr(workflows, "joint_rows", killed)      # where train looks it up
    with pytest.raises(KeyboardInterrupt):
        train_run(cohort, "S1", model="mvlr", out=tmp_path / "runs")
    (run,) = (tmp_path / "runs" / "train").iterdir()
    assert (run / "model.safetensors").is_file() and not (run / "metrics.json").exists()
    with pytest.raises(EMGFileError, match="run is incomplete"):
        require_complete(run)
    res = runner.invoke(app, ["-q", "predict", "--run", str(run), "--data", str(cohort),
                              "--out", str(tmp_path / "p.csv")])
    assert res.exit_code == 1 and f"{run}: run is incomplete" in res.stderr
    assert not (tmp_path / "p.csv").exists()


def test_complete_run_predicts(cohort, trained, tmp_path):
    assert require_complete(trained) == trained
    out = tmp_path / "p.csv"
    res = runner.invoke(app, ["-q", "predict", "--run", str(trained), "--data", str(cohort),
                              "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert out.stat().st_size > 1000


def test_cohort_overwrite_leaves_no_stale_trials(tmp_path):
    out = tmp_path / "c"
    assert runner.invoke(app, ["-q", *_cohort(out, "--trials", "2", "--seed", "1")]
                         ).exit_code == 0
    assert sorted(p.name for p in (out / "S1" / "MJ").iterdir()) == ["T0", "T1"]
    res = runner.invoke(app, ["-q", *_cohort(out, "--seed", "2", "--overwrite")])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (out / "S1" / "MJ").iterdir()) == ["T0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]         # no temp, no lock
    ref = tmp_path / "ref"
    assert runner.invoke(app, ["-q", *_cohort(ref, "--seed", "2")]).exit_code == 0
    assert _tree(out) == _tree(ref)


def _write_cohort(out, seed, barrier, queue):
    from emgdz.sim.cohort import simulate_cohort

    barrier.wait()
    try:
        simulate_cohort(1, 1, seed=seed, duration=2.0, jobs=1, out=out)
        queue.put((seed, "ok"))
    except (EMGFileError, ValueError) as exc:
        queue.put((seed, str(exc)))


def test_concurrent_cohort_writers_never_mix(tmp_path):
    ctx = mp.get_context("fork")
    out = tmp_path / "c"
    barrier, queue = ctx.Barrier(2), ctx.Queue()
    procs = [ctx.Process(target=_write_cohort, args=(out, s, barrier, queue)) for s in (1, 2)]
    for p in procs:
        p.start()
    got = dict(queue.get(timeout=120) for _ in procs)
    for p in procs:
        p.join(timeout=60)
    winners = [s for s, msg in got.items() if msg == "ok"]
    assert len(winners) == 1, got
    (loser_msg,) = (m for m in got.values() if m != "ok")
    assert "is writing it" in loser_msg or "is not empty" in loser_msg
    ref = tmp_path / "ref"
    assert runner.invoke(app, ["-q", *_cohort(ref, "--seed", str(winners[0]))]).exit_code == 0
    assert _tree(out) == _tree(ref)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c", "ref"]


def test_stale_lock_and_temporaries_are_cleaned(tmp_path):
    """A killed `simulate cohort` leaves its lock and temporary folder; the next run takes
    the stale lock over and removes the temporary."""
    dead = mp.get_context("fork").Process(target=os._exit, args=(0,))
    dead.start()
    dead.join()
    (tmp_path / ".c.lock").write_text(f"{dead.pid} {platform.node()}\n")
    (tmp_path / f".c.tmp-{dead.pid}-abc123" / "S1").mkdir(parents=True)
    res = runner.invoke(app, ["-q", *_cohort(tmp_path / "c")])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c"]


def test_stale_cache_build_is_cleaned(tmp_path, monkeypatch):
    import emgdz.sim.cohort as cohort_mod
    from emgdz import evaluate as ev

    monkeypatch.setenv("EMGDZ_CACHE_DIR", str(tmp_path))
    dead = mp.get_context("fork").Process(target=os._exit, args=(0,))
    dead.start()
    dead.join()

    def fake(n, t, *, out, **kw):                 # the simulation itself is not under test
        (Path(out) / "S1").mkdir(parents=True)
        return Path(out)

    monkeypatch.setattr(cohort_mod, "simulate_cohort", fake)
    from emgdz import __version__
    from emgdz.sim import SIM_VERSION

    name = f"cohort-v{__version__}-sim{SIM_VERSION}-seed0-1x1-2s"
    orphans = [tmp_path / f"{name}.tmp{dead.pid}", tmp_path / f".{name}.tmp{dead.pid}.lock",
               tmp_path / f".{name}.tmp{dead.pid}.tmp-{dead.pid}-ab12cd"]
    for o in orphans:
        o.mkdir() if not o.name.endswith(".lock") else o.write_text("1\n")
    root = ev.default_cohort(1, 1, 2.0, 0)
    assert root == tmp_path / name and (root / ".complete").is_file()
    assert not any(o.exists() for o in orphans)
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]
