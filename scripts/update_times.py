"""Regenerate every time the project quotes from benchmark results (never hand-edited).

Reads one or more JSON files of ``scripts/bench_cli.py --json`` (later files win for a
command timed in several), writes their union to ``docs/bench/cli_times.json`` (the record
the quotes come from), and rewrites:

* the block between ``<!-- times:begin -->`` and ``<!-- times:end -->`` in README.md and
  docs/getting-started.md (a table: command, wall time, CPU-seconds, the machine's load);
* ``src/emgdz/configs/bench/times.yaml``, which the reports read for the full
  reproduction's time (:data:`emgdz.report.writer.FULL_RUN`).

Usage::

    python scripts/bench_cli.py --json a.json            # fast commands + the --quick runs
    python scripts/bench_cli.py --full --only evaluate_full --json b.json
    python scripts/update_times.py a.json b.json
    python scripts/update_times.py                      # rewrite from the stored record

``--check`` exits 1 when a file differs from what the record gives (the test suite runs
it), instead of writing.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "bench" / "cli_times.json"
YAML = ROOT / "src" / "emgdz" / "configs" / "bench" / "times.yaml"
PAGES = (ROOT / "README.md", ROOT / "docs" / "getting-started.md")
BEGIN, END = "<!-- times:begin -->", "<!-- times:end -->"

#: command name -> what the table calls it
LABELS = {
    "help": "`emgdz --help`",
    "version": "`emgdz --version`",
    "error_train_data": "an argument error (`emgdz train --data MISSING`)",
    "error_train_model": "an argument error (`emgdz train --model WRONG`)",
    "error_evaluate_data": "an argument error (`emgdz evaluate --data MISSING`)",
    "evaluate_quick": "`make demo` = `emgdz evaluate --quick`",
    "validate_quick": "`emgdz evaluate validate --quick`",
    "thresholds_quick": "`emgdz evaluate thresholds --quick`",
    "evaluate_full": "the full reproduction, `emgdz evaluate`",
    "make_test": "`make test` (its test suite)",
}


def span(seconds: float) -> str:
    """``0.42 s``, ``41 s`` or ``12 min 42 s``.

    Parameters
    ----------
    seconds : float

    Returns
    -------
    str
    """
    if seconds < 10:
        return f"{seconds:.2f} s"
    s = int(round(seconds))
    return f"{s} s" if s < 60 else f"{s // 60} min {s % 60:02d} s"


def merge(docs: list[dict]) -> dict:
    """One record from several benchmark results: per command the latest measurement,
    with the run's date, load and note.

    Parameters
    ----------
    docs : list of dict
        Results of ``bench_cli.py --json``, oldest first.

    Returns
    -------
    dict
        ``{"commands": {name: {"wall_s", "cpu_s", "n", "started", "note", "load_1min",
        "target_s"}}}``.
    """
    out: dict = {"commands": {}}
    for doc in docs:
        for name, s in doc["summary"].items():
            runs = doc["runs"][name]["new"]
            loads = sorted(r["load_1min"] for r in runs)
            steals = sorted(r["steal"] for r in runs if r.get("steal") is not None)
            out["commands"][name] = {
                "wall_s": s["new"]["wall_s"], "cpu_s": s["new"]["cpu_s"],
                "n": s["new"]["n"], "target_s": s["target_s"],
                "load_1min": loads[len(loads) // 2], "cpus": runs[0]["cpus"],
                **({"steal": steals[len(steals) // 2]} if steals else {}),
                "started": doc["started"], "note": doc.get("note", ""),
                **({"old_wall_s": s["old"]["wall_s"], "old_cpu_s": s["old"]["cpu_s"],
                    "baseline": doc["baseline"]} if "old" in s else {})}
    return out


def table(record: dict) -> str:
    """The markdown block the pages quote.

    Parameters
    ----------
    record : dict
        As :func:`merge` returns.

    Returns
    -------
    str
    """
    cmds = record["commands"]
    lines = ["| command | wall time | CPU-seconds | the baseline commit (wall, CPU) | "
             "machine load (1-min average, cores, CPU time stolen by the host) | "
             "target (idle 2-core machine) |",
             "|---|---|---|---|---|---|"]
    for name, label in LABELS.items():
        c = cmds.get(name)
        if c is None:
            lines.append(f"| {label} | not measured yet | | | | |")
            continue
        med = f" (median of {c['n']})" if c["n"] > 1 else ""
        old = (f"{span(c['old_wall_s'])}, {c['old_cpu_s']:.2f} CPU-s"
               if "old_wall_s" in c else "")
        target = "" if c["target_s"] in (None, float("inf")) else f"≤ {span(c['target_s'])}"
        steal = f", {100 * c['steal']:.0f} % stolen" if c.get("steal") is not None else ""
        lines.append(f"| {label} | {span(c['wall_s'])}{med} | {c['cpu_s']:.2f} | {old} | "
                     f"{c['load_1min']:g} on {c['cpus']}{steal} | {target} |")
    notes = sorted({f"{c['started'][:10]}: {c['note']}"
                    + (f"; baseline `{c['baseline']}`" if c.get("baseline") else "")
                    for c in cmds.values()})
    lines += ["", "Measured with `scripts/bench_cli.py` (" + "; ".join(notes) + "). "
              "CPU-seconds (user + system, the command and its worker processes) change far "
              "less with the load than wall time, which on a loaded machine is several "
              "times what an idle one gives (contention still inflates CPU-seconds "
              "somewhat). An idle 2-core machine needs at least CPU-seconds / 2 of wall "
              "time. A row's two trees ran interleaved, in the same state of the machine: "
              "compare them with each other rather than with another row or day (this "
              "shared machine's speed changes by up to 1.5x within hours). The table is "
              "written by "
              "`scripts/update_times.py` from `docs/bench/cli_times.json`."]
    return "\n".join(lines)


def times_yaml(record: dict) -> str:
    """``times.yaml``: the full reproduction's measured time, or null.

    Parameters
    ----------
    record : dict
        As :func:`merge` returns.

    Returns
    -------
    str
    """
    full = record["commands"].get("evaluate_full")
    head = ("# Written by scripts/update_times.py from docs/bench/cli_times.json; do not "
            "edit.\n# The reports quote the full reproduction's time from here.\n")
    if full is None:
        return head + "full_run: null\n"
    machine = (f"{full['cpus']} cores, 1-min load {full['load_1min']:g}"
               + (f"; {full['note']}" if full["note"] else ""))
    return head + (f"full_run:\n  command: emgdz evaluate --out runs\n"
                   f"  seconds: {full['wall_s']}\n  cpu_seconds: {full['cpu_s']}\n"
                   f"  measured: {json.dumps(full['started'][:10])}\n"
                   f"  machine: {json.dumps(machine, ensure_ascii=False)}\n")


def rewrite(text: str, block: str, path: Path) -> str:
    """``text`` with its times block replaced by ``block``.

    Parameters
    ----------
    text : str
    block : str
    path : Path
        For the message when the markers are missing.

    Returns
    -------
    str
    """
    pat = re.compile(re.escape(BEGIN) + r".*?" + re.escape(END), re.S)
    if not pat.search(text):
        raise SystemExit(f"{path}: no {BEGIN} ... {END} block")
    return pat.sub(lambda _: f"{BEGIN}\n{block}\n{END}", text)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", nargs="*", type=Path, help="bench_cli.py --json files")
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    args = ap.parse_args()
    if args.results:
        record = merge([json.loads(p.read_text()) for p in args.results])
        if RECORD.exists() and not args.check:    # commands not timed now: kept
            old = json.loads(RECORD.read_text())["commands"]
            record["commands"] = {**old, **record["commands"]}
    else:
        record = json.loads(RECORD.read_text())
    wanted = {RECORD: json.dumps(record, indent=1) + "\n", YAML: times_yaml(record)}
    for page in PAGES:
        wanted[page] = rewrite(page.read_text(), table(record), page)
    stale = [p for p, text in wanted.items() if not p.exists() or p.read_text() != text]
    if args.check:
        if stale:
            sys.exit("out of date (run scripts/update_times.py): "
                     + ", ".join(str(p.relative_to(ROOT)) for p in stale))
        return
    for p in stale:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(wanted[p])
        print(f"wrote {p.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
