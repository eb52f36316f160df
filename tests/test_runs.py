import json
import logging

import pandas as pd
import yaml

from emgdz.runs import RunDir, environment


def test_run_directory_contents(tmp_path):
    run = RunDir.create(tmp_path, "exp", config={"a": 1, "b": [1, 2]}, seed=7)
    logging.getLogger("emgdz").info("hello run")
    run.write_json("metrics.json", {"x": float("nan"), "y": 2})
    run.write_table(pd.DataFrame({"a": [1, 2]}), "tables/t")
    run.close()
    p = run.path
    assert p.parent.name == "exp"
    assert yaml.safe_load((p / "config.yaml").read_text()) == {"a": 1, "b": [1, 2]}
    env = json.loads((p / "env.json").read_text())
    assert env["seed"] == 7 and "torch" in env["versions"]
    assert json.loads((p / "metrics.json").read_text()) == {"x": None, "y": 2}
    assert (p / "tables/t.csv").exists() and (p / "tables/t.parquet").exists()
    assert "hello run" in (p / "log.txt").read_text()
    assert not list(p.rglob("*.tmp"))


def test_environment_has_versions():
    env = environment(seed=1)
    assert env["versions"]["numpy"] and env["cpu_count"] >= 1
