import json

import pytest
from typer.testing import CliRunner

from emgdz.cli.app import app
from tests.data.test_quesada import corrupt

runner = CliRunner()


def test_data_check_summary(public_dir):
    root, _ = public_dir
    res = runner.invoke(app, ["data", "check", str(root)])
    assert res.exit_code == 0, res.output
    assert "2 subject(s), 4 trial(s)" in res.output
    assert "torque:elbow_flexion" in res.output and "emg:BRD" in res.output


def test_data_check_json(public_dir):
    root, _ = public_dir
    res = runner.invoke(app, ["-q", "data", "check", str(root), "--json"])
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    assert doc["n_subjects"] == 2 and set(doc["torque"]) == {"shoulder_elv", "elbow_flexion"}


@pytest.mark.parametrize("case, needle", [
    ("missing_file", "muscleTorque.csv: required file is missing"),
    ("cut_row", "emgFilt.csv: line"),
    ("nan_cell", "has 1 NaN/inf"),
    ("lengths", "files have different lengths"),
])
def test_data_check_fails_with_one_line(public_dir, case, needle):
    root, _ = public_dir
    corrupt(root / "S1" / "MJ" / "T0", case)
    res = runner.invoke(app, ["data", "check", str(root)])
    assert res.exit_code == 1
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and needle in err[0]
    assert "Traceback" not in res.output


def test_version_and_info():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout.startswith("emgdz ")
    res = runner.invoke(app, ["info", "--json"])
    assert res.exit_code == 0 and "torch_threads" in json.loads(res.stdout)
