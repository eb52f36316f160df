"""The experiment configurations in the top-level ``configs/``: each resolves through the
CLI's own path (``emgdz config show`` and the command on its ``# usage:`` line, with the
evaluation itself replaced), has no unknown key, and says what it sets. Nothing runs."""

import re
import shlex
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from emgdz.cli.app import app
from emgdz.evaluate import EvalConfig

ROOT = Path(__file__).parents[1]
CONFIGS = sorted((ROOT / "configs").glob("*.yaml"))
FIVE = ["mvlr", "nlmap", "4hnn", "lstm", "cnn_lstm"]
runner = CliRunner()


def _usage(path: Path) -> list[str]:
    """The arguments of the file's ``# usage: emgdz ... --config configs/NAME.yaml`` line."""
    m = re.search(r"^# usage: emgdz (.+)$", path.read_text(), re.M)
    assert m, f"{path.name}: no '# usage: emgdz ...' line"
    args = shlex.split(m.group(1))
    assert args[-2:] == ["--config", f"configs/{path.name}"], args
    return args[:-2]


def _flat(doc: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in doc.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _show(path: Path, command: str = "evaluate") -> dict:
    res = runner.invoke(app, ["config", "show", command, "--config", str(path)])
    assert res.exit_code == 0, res.output
    return yaml.safe_load(res.stdout)


@pytest.fixture
def captured(monkeypatch, tmp_path):
    """``emgdz evaluate`` up to the evaluation: the ``(kind, EvalConfig)`` it would run."""
    calls = []

    def fake_evaluate(kind, cfg, out, progress=True):
        calls.append((kind, cfg))
        return tmp_path / "run"

    monkeypatch.setattr("emgdz.evaluate.evaluate", fake_evaluate)
    return calls


def _run_usage(path: Path, captured, tmp_path) -> tuple[str, EvalConfig]:
    args = _usage(path)
    res = runner.invoke(app, [*args, "--config", str(path), "--out", str(tmp_path / "runs")])
    assert res.exit_code == 0, res.output
    assert len(captured) == 1
    return captured[0]


def test_there_are_configs_and_each_is_documented():
    names = {p.name for p in CONFIGS}
    assert {"paper-full.yaml", "quick.yaml", "assistance.yaml"} <= names
    readme = (ROOT / "configs" / "README.md").read_text()
    for name in names:
        assert f"`{name}`" in readme, f"configs/README.md does not describe {name}"


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_config_resolves_to_what_it_says(path):
    args = _usage(path)
    assert args[0] == "evaluate", "only evaluate configurations are checked here"
    data = yaml.safe_load(path.read_text())
    assert isinstance(data, dict) and data, f"{path.name} sets nothing"
    shown = _flat(_show(path))
    for key, value in _flat(data).items():
        assert key in shown, f"{path.name}: {key} is not in the effective configuration"
        assert shown[key] == value, f"{path.name}: {key} resolves to {shown[key]!r}"


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_config_runs_through_its_usage_command(path, captured, tmp_path):
    kind, cfg = _run_usage(path, captured, tmp_path)
    data = yaml.safe_load(path.read_text())
    for key, value in data.get("evaluate", {}).items():
        got = getattr(cfg, key)
        assert (list(got) if isinstance(got, tuple) else got) == value, key


def test_paper_full_is_the_paper_protocol_and_the_defaults(captured, tmp_path):
    ev = _show(ROOT / "configs" / "paper-full.yaml")["evaluate"]
    assert (ev["subjects"], ev["trials"], ev["duration"]) == (17, 10, 30.0)
    assert ev["models"] == FIVE and ev["assist_subjects"] == 5 and ev["quick"] is False
    kind, cfg = _run_usage(ROOT / "configs" / "paper-full.yaml", captured, tmp_path)
    assert kind == "all"
    from emgdz.sim.human import overrides_of

    assert cfg.model_overrides == {} and overrides_of(cfg.human) == {}   # the frozen human
    assert cfg.key(kind) == EvalConfig().key(kind)           # the same run folder


def test_quick_is_what_quick_does(captured, tmp_path):
    ev = _show(ROOT / "configs" / "quick.yaml")["evaluate"]
    assert ev["quick"] is True
    assert (ev["subjects"], ev["duration"], ev["assist_subjects"]) == (4, 15.0, 2)
    kind, cfg = _run_usage(ROOT / "configs" / "quick.yaml", captured, tmp_path)
    assert cfg.resolved() == EvalConfig(quick=True, jobs=cfg.jobs,
                                        submitit=cfg.submitit).resolved()
    assert cfg.key(kind) == EvalConfig(quick=True).key(kind)


def test_assistance_is_experiment_2_at_the_paper_rule(captured, tmp_path):
    doc = _show(ROOT / "configs" / "assistance.yaml")
    assert doc["evaluate"]["assist_subjects"] == 5 and doc["evaluate"]["duration"] == 30.0
    assert doc["evaluate"]["assist_tasks"] == ["ptt", "ltt", "rr", "pp"]
    assert doc["models"]["4hnn"]["delta"] == 0.05
    kind, cfg = _run_usage(ROOT / "configs" / "assistance.yaml", captured, tmp_path)
    assert kind == "assistance" and cfg.model_overrides == {}
    assert cfg.key(kind) == EvalConfig().key(kind)


def test_a_wrong_key_in_a_copy_is_refused_in_one_line(captured, tmp_path):
    text = (ROOT / "configs" / "paper-full.yaml").read_text()
    assert "  subjects: 17" in text
    copy = tmp_path / "my-run.yaml"
    copy.write_text(text.replace("  subjects: 17", "  subject: 17"))
    line = (f"error: {copy}: unknown key 'evaluate.subject'; did you mean "
            f"'evaluate.subjects'?")
    res = runner.invoke(app, ["config", "show", "evaluate", "--config", str(copy)])
    assert res.exit_code == 1 and res.stderr.strip() == line and res.stdout == ""
    res = runner.invoke(app, ["evaluate", "--config", str(copy), "--out",
                              str(tmp_path / "runs")])
    assert res.exit_code == 1 and res.stderr.strip() == line
    assert captured == [] and not (tmp_path / "runs").exists()      # nothing ran
