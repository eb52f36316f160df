"""The generated documentation pages cover the whole CLI and every configuration key (the
site itself is built with ``mkdocs build --strict`` by ``make docs`` in CI)."""

import dataclasses
import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _hooks():
    spec = importlib.util.spec_from_file_location("emgdz_docs_hooks", ROOT / "docs" / "hooks.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_cli_reference_lists_every_command_and_option():
    text = _hooks().cli_reference()
    for cmd in ("emgdz", "emgdz train", "emgdz predict", "emgdz data check",
                "emgdz simulate cohort", "emgdz simulate plot", "emgdz evaluate",
                "emgdz evaluate guarantee", "emgdz config show"):
        assert f"## `{cmd}`" in text, cmd
    assert "| `--set` | KEY.SUB=VALUE |" in text and "<bool>" not in text


def test_config_reference_lists_every_key_with_a_source():
    from emgdz.sim.subject import AbleConfig

    text = _hooks().config_reference()
    for f in dataclasses.fields(AbleConfig):
        row = next(ln for ln in text.splitlines() if ln.startswith(f"| `robot.{f.name}` |"))
        assert row.rstrip().endswith("`configs/robot/able.yaml` |"), row
    for key in ("sim.tasks.duration", "evaluate.subjects", "human.model_error"):
        assert f"| `{key}` |" in text, key
    assert "| `hidden` | `32` |" in text


def test_every_docs_page_is_in_the_nav():
    import yaml

    nav = yaml.safe_load((ROOT / "mkdocs.yml").read_text().replace("!!python", ""))["nav"]
    pages = {v for item in nav for v in item.values()}
    assert pages == {p.name for p in (ROOT / "docs").glob("*.md")}
