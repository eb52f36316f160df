"""Issue 26, configuration: YAML 1.2 numbers, size and alias caps on every YAML read,
``--set`` / ``--config`` checked like the flags before anything is written, and messages
that name the key or option and the allowed range (a table of CLI cases)."""

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from emgdz._core.yamlcfg import MAX_YAML_BYTES, MAX_YAML_NODES, YAMLInputError, safe_load
from emgdz.cli.app import app
from emgdz.data.mapping import load_mapping
from emgdz.evaluate import EvalConfig
from emgdz.overrides import parse_set

runner = CliRunner()
BIG = 600 << 20                      # a 600 MB file (sparse: no disk used)


def _laughs(levels: int) -> str:
    """A config whose ``model.window`` expands to 10**levels nodes through aliases."""
    lines = ["model:", "  window:", "    - &l0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"    - &l{i} [{', '.join([f'*l{i - 1}'] * 10)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def _files(tmp: Path) -> None:
    """The inputs the table's cases refer to, written under ``tmp``."""
    with open(tmp / "big.yaml", "wb") as fh:           # one 600 MB line
        fh.write(b"model: {hidden: 64, note: '")
        fh.truncate(BIG)
    with open(tmp / "bigmap.yaml", "wb") as fh:        # a valid mapping, a 600 MB comment
        fh.write(b"emg:\n  fs: 2000\n# ")
        fh.truncate(BIG)
    (tmp / "laughs.yaml").write_text(_laughs(8))
    # an empty dataset folder: a missing one is refused first, before the library loads
    (tmp / "nodata").mkdir()
    (tmp / "subj").mkdir()
    (tmp / "subj" / "S1.json").write_text("{}")


# (case, argv with {tmp}, words the one-line message must contain)
EVAL = ["evaluate", "--out", "{tmp}/runs", "--data", "{tmp}/nodata"]
CASES = [
    ("config-600MB", ["train", "--data", "{tmp}/nodata", "--subject", "S1", "--out",
                      "{tmp}/runs", "--config", "{tmp}/big.yaml"],
     ["big.yaml", str(BIG), "bytes"]),
    ("mapping-600MB", ["data", "check", "{tmp}/nodata", "--mapping", "{tmp}/bigmap.yaml"],
     ["bigmap.yaml", str(BIG), "bytes"]),
    ("billion-laughs", ["train", "--data", "{tmp}/nodata", "--subject", "S1", "--out",
                        "{tmp}/runs", "--config", "{tmp}/laughs.yaml"],
     ["laughs.yaml", "aliases", str(MAX_YAML_NODES)]),
    ("config-dev-zero", ["train", "--data", "{tmp}/nodata", "--subject", "S1", "--out",
                         "{tmp}/runs", "--config", "/dev/zero"],
     ["/dev/zero", "not a regular file"]),
    ("set-executor", [*EVAL, "--set",
                      "evaluate.executor=foo"], ["evaluate.executor", "foo", "process"]),
    ("set-seed", [*EVAL, "--set", "evaluate.seed=-1"],
     ["evaluate.seed", "-1", ">= 0"]),
    ("set-jobs", [*EVAL, "--set", "evaluate.jobs=0"],
     ["evaluate.jobs", "0", ">= 1"]),
    ("set-duration-inf", ["simulate", "cohort", "--out", "{tmp}/runs", "--set",
                          "sim.tasks.duration=.inf"], ["sim.tasks.duration", "inf", "> 0"]),
    ("models-empty", [*EVAL, "--models", ""],
     ["--models", "mvlr"]),
    ("opset-99", ["export", "{tmp}/runs/m.onnx", "--run", "{tmp}/norun", "--opset", "99"],
     ["--opset", "99", "13"]),
    ("upper-mass-nan", ["simulate", "cohort", "--out", "{tmp}/runs", "--set",
                        "robot.upper_mass=.nan"], ["robot.upper_mass", "nan", "> 0"]),
    ("upper-mass-neg", ["simulate", "cohort", "--out", "{tmp}/runs", "--set",
                        "robot.upper_mass=-5"], ["robot.upper_mass", "-5", "> 0"]),
    ("protocol-empty", ["train", "--data", "{tmp}/nodata", "--subject", "S1", "--out",
                        "{tmp}/runs", "--protocol", ""], ["--protocol", "MJ"]),
    ("out-subject-folder", ["simulate", "cohort", "--out", "{tmp}/subj", "--subjects", "1",
                            "--trials", "0"], ["--out", "S1.json", "subject"]),
]


@pytest.mark.parametrize("case,argv,words", CASES, ids=[c[0] for c in CASES])
def test_bad_config_is_one_line_before_any_output(tmp_path, case, argv, words):
    _files(tmp_path)
    res = runner.invoke(app, [a.replace("{tmp}", str(tmp_path)) for a in argv])
    out = res.output.strip()
    assert res.exit_code == 1, (case, out)
    assert "Traceback" not in out and res.exception is None or isinstance(
        res.exception, SystemExit), (case, out)
    assert len(out.splitlines()) == 1 and out.startswith("error: "), (case, out)
    for w in words:
        assert w in out, (case, w, out)
    assert "overwrite=True" not in out
    # before any work: no output folder (a wall-clock bound here failed on a loaded
    # machine when the case was the first to import onnx; times live in the benchmarks)
    assert not (tmp_path / "runs").exists(), (case, "a run folder was created")


@pytest.mark.parametrize("text,value", [
    ("1e9", 1e9), ("1e-3", 1e-3), ("1.0e3", 1000.0), ("-.5", -0.5), ("+2E+2", 200.0),
    ("12", 12), ("1.5", 1.5), ("1_000", 1000), ("0x1f", 31), ("abc", "abc"), ("1.", 1.0),
])
def test_yaml_12_numbers(text, value):
    got = safe_load(text)
    assert got == value and type(got) is type(value)
    # every value PyYAML read as a number before is read the same
    old = yaml.safe_load(text)
    if not isinstance(old, str):
        assert old == got and type(old) is type(got)


def test_inf_and_nan_are_numbers():
    assert safe_load(".inf") == float("inf") and safe_load("-.inf") == float("-inf")
    nan = safe_load(".nan")
    assert isinstance(nan, float) and nan != nan


@pytest.mark.parametrize("item,key,value", [
    ("sim.human.model_error=1e9", ("sim", "human", "model_error"), 1e9),
    ("model.lr=1e-3", ("model", "lr"), 1e-3),
])
def test_exponent_values_are_accepted(item, key, value):
    node = parse_set([item])
    for k in key:
        node = node[k]
    assert node == value


def test_exponent_lr_trains_config(tmp_path):
    """``--set model.lr=1e-3`` gets through the override checks (``config show``)."""
    res = runner.invoke(app, ["config", "show", "train", "--set", "model.lr=1e-3"])
    assert res.exit_code == 0, res.output
    assert "lr: 0.001" in res.output


def test_model_error_1e9_accepted():
    res = runner.invoke(app, ["config", "show", "simulate", "--set",
                              "sim.human.model_error=1e9"])
    assert res.exit_code == 0, res.output
    assert "model_error: 1000000000.0" in res.output


def test_alias_cap_counts_expanded_nodes():
    with pytest.raises(YAMLInputError, match="aliases"):
        safe_load(_laughs(6))
    assert len(safe_load(_laughs(3))["model"]["window"]) == 3    # 1,110 nodes: fine
    with pytest.raises(YAMLInputError, match="itself"):
        safe_load("a: &a [*a]")


def test_mapping_size_cap_names_file(tmp_path):
    p = tmp_path / "m.yaml"
    with open(p, "wb") as fh:
        fh.write(b"emg:\n  fs: 2000\n# ")
        fh.truncate(MAX_YAML_BYTES + 1)
    with pytest.raises(Exception, match="m.yaml.*bytes"):
        load_mapping(p)


@pytest.mark.parametrize("kw,words", [
    ({"seed": -1}, "evaluate.seed"), ({"jobs": 0}, "evaluate.jobs"),
    ({"executor": "foo"}, "evaluate.executor"), ({"models": ()}, "evaluate.models"),
    ({"duration": float("inf")}, "evaluate.duration"), ({"trials": 0}, "evaluate.trials"),
])
def test_evalconfig_checks_its_ranges(kw, words):
    with pytest.raises(ValueError, match=words.replace(".", r"\.")):
        EvalConfig(**kw)
