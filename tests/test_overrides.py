"""--config / --set: validated against the frozen dataclasses, closest-key suggestions,
precedence, and the effective config in the run folder and in `emgdz config show`."""

import json

import pytest
import yaml
from typer.testing import CliRunner

from emgdz import overrides
from emgdz.cli.app import app
from emgdz.cli.config import default_sections
from emgdz.models.config import model_config
from emgdz.sim.subject import load_able_config

runner = CliRunner()


def test_parse_set_nests_and_reads_yaml_values():
    assert overrides.parse_set(["model.hidden=64", "sim.tasks.duration=2.5",
                                "robot.viscous=[1, 2]", "evaluate.quick=true"]) == {
        "model": {"hidden": 64}, "sim": {"tasks": {"duration": 2.5}},
        "robot": {"viscous": [1, 2]}, "evaluate": {"quick": True}}
    with pytest.raises(ValueError, match="expected KEY.SUB=VALUE"):
        overrides.parse_set(["model.hidden"])
    with pytest.raises(ValueError, match="expected KEY.SUB=VALUE"):
        overrides.parse_set(["model..hidden=3"])


def test_apply_validates_types_and_converts():
    able = load_able_config()
    new = overrides.apply(able, {"viscous": [1, 2], "upper_mass": 3})
    assert new.viscous == (1.0, 2.0) and isinstance(new.viscous[0], float)
    assert new.upper_mass == 3.0 and isinstance(new.upper_mass, float)
    assert able.upper_mass != 3.0                                # frozen original intact
    with pytest.raises(ValueError, match=r"viscous = \[1, 2, 3\] must be a list of 2"):
        overrides.apply(able, {"viscous": [1, 2, 3]})
    with pytest.raises(ValueError, match="hidden = 'big' must be an integer"):
        overrides.apply(model_config("4hnn"), {"hidden": "big"})
    with pytest.raises(ValueError, match="hidden = 2.5 must be an integer"):
        overrides.apply(model_config("4hnn"), {"hidden": 2.5})


def test_unknown_key_suggests_the_closest():
    with pytest.raises(ValueError, match=r"unknown key 'model.hiden'; did you mean "
                                         r"'model.hidden'\?"):
        overrides.resolve(default_sections("train"), sets=["model.hiden=3"])
    with pytest.raises(ValueError, match=r"'sim.tasks.duraton'; did you mean "
                                         r"'sim.tasks.duration'"):
        overrides.resolve(default_sections("simulate"), sets=["sim.tasks.duraton=3"])
    with pytest.raises(ValueError, match=r"unknown section 'robt'.*did you mean 'robot'"):
        overrides.resolve(default_sections("simulate"), sets=["robt.upper_mass=3"])
    with pytest.raises(ValueError, match=r"'models.4hn'; did you mean 'models.4hnn'"):
        overrides.resolve(default_sections("evaluate"), sets=["models.4hn.lr=0.1"])


def test_file_then_set_precedence(tmp_path):
    f = tmp_path / "o.yaml"
    f.write_text("model:\n  hidden: 16\n  lr: 0.01\n")
    out = overrides.resolve(default_sections("train"), config=f, sets=["model.hidden=8"])
    assert out["model"].hidden == 8 and out["model"].lr == 0.01
    f.write_text("- a\n")
    with pytest.raises(ValueError, match="top level must be a mapping"):
        overrides.resolve(default_sections("train"), config=f)
    f.write_text("model: {hidden: [\n")
    with pytest.raises(ValueError, match="invalid YAML"):
        overrides.resolve(default_sections("train"), config=f)


def test_config_show_and_cli_errors(tmp_path):
    res = runner.invoke(app, ["config", "show", "train", "--model", "mvlr",
                              "--set", "model.max_epochs=7"])
    assert res.exit_code == 0, res.output
    doc = yaml.safe_load(res.stdout)
    assert doc["model"]["family"] == "mvlr" and doc["model"]["max_epochs"] == 7
    res = runner.invoke(app, ["config", "show", "simulate", "--set", "robot.fore_mas=1"])
    assert res.exit_code == 1
    assert res.stderr.strip() == ("error: --set: unknown key 'robot.fore_mas'; did you mean "
                                  "'robot.fore_mass'?")
    res = runner.invoke(app, ["evaluate", "--set", "evaluate.subjcts=2", "--out",
                              str(tmp_path)])
    assert res.exit_code == 1 and "did you mean 'evaluate.subjects'" in res.stderr
    assert not (tmp_path / "evaluate").exists()                  # nothing half-written
    res = runner.invoke(app, ["evaluate", "--set", "evaluate.human={model_error: 0.2}",
                              "--out", str(tmp_path)])
    assert res.exit_code == 1 and "set human.KEY instead" in res.stderr
    res = runner.invoke(app, ["config", "show", "evaluate", "--set", "human.model_error=0.2"])
    doc = yaml.safe_load(res.stdout)
    assert doc["human"]["model_error"] == 0.2 and "human" not in doc["evaluate"]


def test_train_set_reaches_the_run_folder(tmp_path):
    data = tmp_path / "c"
    res = runner.invoke(app, ["-q", "simulate", "cohort", "--subjects", "1", "--trials",
                              "2", "--duration", "4", "--seed", "3", "--out", str(data),
                              "--set", "robot.upper_mass=2.5"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["-q", "train", "--data", str(data), "--subject", "S1",
                              "--model", "mvlr", "--train-trials", "1", "--out",
                              str(tmp_path / "runs"), "--json", "--set",
                              "model.max_epochs=3", "--set", "model.delta=0.1"])
    assert res.exit_code == 0, res.output
    run = json.loads(res.stdout)["run"]
    cfg = yaml.safe_load(open(f"{run}/config.yaml"))
    assert cfg["model"]["max_epochs"] == 3 and cfg["model"]["delta"] == 0.1
    model = json.load(open(f"{run}/model.json"))
    assert model["config"]["max_epochs"] == 3 and model["config"]["delta"] == 0.1
