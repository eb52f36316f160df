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

    def leaves(item):                       # a page, {title: page} or {title: [items]}
        if isinstance(item, str):
            return {item}
        if isinstance(item, list):
            return set().union(*map(leaves, item))
        return set().union(*map(leaves, item.values()))

    docs = ROOT / "docs"
    assert leaves(nav) == {p.relative_to(docs).as_posix() for p in docs.rglob("*.md")}


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"emgdz_{name}", ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quoted_times_are_generated_from_the_benchmark_record():
    """README.md, docs/getting-started.md and the reports' times.yaml say what
    docs/bench/cli_times.json holds (scripts/update_times.py --check), and nothing quotes
    a time by hand."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "update_times.py"),
                           "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    for page in ("README.md", "docs/getting-started.md", "docs/details.md"):
        assert "3 min 18" not in (ROOT / page).read_text(), page


def test_the_times_table_shows_medians_cpu_seconds_and_the_baseline():
    bench, upd = _script("bench_cli"), _script("update_times")
    runs = {"help": {"argv": ["--help"], "target_s": 0.5,
                     "old": [{"wall_s": w, "cpu_s": 0.8, "load_1min": 1.0, "cpus": 2}
                             for w in (1.0, 3.0, 2.0)],
                     "new": [{"wall_s": w, "cpu_s": c, "load_1min": 1.0, "cpus": 2}
                             for w, c in ((0.3, 0.2), (0.4, 0.3), (0.9, 0.25))]}}
    summary = bench.summarise(runs)
    assert summary["help"]["new"] == {"wall_s": 0.4, "cpu_s": 0.25, "n": 3}
    assert summary["help"]["old"]["wall_s"] == 2.0 and summary["help"]["meets_target"]
    doc = {"started": "2026-12-20T00:00:00+00:00", "baseline": "main (abc1234)",
           "note": "idle", "summary": summary, "runs": runs}
    text = upd.table(upd.merge([doc]))
    assert ("| `emgdz --help` | 0.40 s (median of 3) | 0.25 | 2.00 s, 0.80 CPU-s | 1 on 2 "
            "| ≤ 0.50 s |") in text
    assert "baseline `main (abc1234)`" in text and "| `emgdz --version` | not measured" in text
    assert upd.times_yaml(upd.merge([doc])).endswith("full_run: null\n")
    # a measured full run: YAML the reports read back, whatever the note says
    import yaml

    runs["evaluate_full"] = {**runs["help"], "target_s": 180.0}
    doc["note"] = "loaded: other workers' tests (and \"quotes\"): 2 cores"
    doc["summary"] = bench.summarise(runs)
    full = yaml.safe_load(upd.times_yaml(upd.merge([doc])))["full_run"]
    assert full["seconds"] == 0.4 and full["cpu_seconds"] == 0.25
    assert full["machine"].endswith(doc["note"]) and full["measured"] == "2026-12-20"


def test_the_site_needs_no_network():
    """MathJax comes from the docs extra and is served by the site (docs/hooks.py); no
    script, stylesheet or font is loaded from another host."""
    import yaml

    cfg = yaml.safe_load((ROOT / "mkdocs.yml").read_text())
    for key in ("extra_javascript", "extra_css"):
        assert not [u for u in cfg.get(key, []) if "://" in str(u)], key
    assert cfg["theme"].get("font") is False
    assert "javascripts/mathjax/tex-mml-chtml.js" in cfg["extra_javascript"]
    root = _hooks()._mathjax_root()
    assert (root / "tex-mml-chtml.js").is_file()
    assert list((root / "output" / "chtml" / "fonts" / "woff-v2").glob("*.woff"))


def test_the_times_table_says_how_much_cpu_the_host_stole():
    bench, upd = _script("bench_cli"), _script("update_times")
    assert bench._steal((10, 1000), (60, 1200)) == 0.25      # 50 of 200 ticks stolen
    assert bench._steal(None, (60, 1200)) is None and bench._steal((1, 5), (1, 5)) is None
    runs = {"help": {"argv": ["--help"], "target_s": 0.5,
                     "new": [{"wall_s": 0.4, "cpu_s": 0.3, "load_1min": 1.0, "cpus": 2,
                              "steal": s} for s in (0.1, 0.3, 0.2)]}}
    doc = {"started": "2026-12-20T00:00:00+00:00", "baseline": None, "note": "x",
           "summary": bench.summarise(runs), "runs": runs}
    assert "| 1 on 2, 20 % stolen |" in upd.table(upd.merge([doc]))
