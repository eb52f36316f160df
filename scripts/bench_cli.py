"""Benchmark: what a user waits for at the command line (issue 27), wall time and
CPU-seconds, this source tree against another commit in the same run.

Timed, each as a fresh ``python -m emgdz.cli.app`` subprocess of the source tree:

* fast (medians of ``--repeats``, default 5): ``emgdz --help``, ``emgdz --version``, and
  three argument errors (a wrong ``--data`` path, a wrong ``--model``, a wrong ``evaluate
  --data``); target <= 0.5 s each on an idle 2-core machine;
* quick (once each, unless ``--fast-only``): ``emgdz evaluate --quick`` (what ``make demo``
  runs; target <= 45 s), ``emgdz evaluate validate --quick`` (<= 20 s), ``emgdz evaluate
  thresholds --quick`` (<= 60 s);
* full (once, only with ``--full``): ``emgdz evaluate`` (target <= 3 min);
* tests (once, only with ``--tests``): ``python -m pytest -q``, what ``make test`` runs
  after ruff, lint-imports and mypy.

Each tree's modules are byte-compiled first (``compileall``), as an installed package
is; without it, where ``PYTHONDONTWRITEBYTECODE`` is set, every command compiles again
the modules whose ``.pyc`` is missing or stale.

CPU-seconds are the user + system time of the command and every process it waited for
(``resource.getrusage(RUSAGE_CHILDREN)`` before and after, so pool workers count): unlike
wall time they hardly change when other work shares the machine, so they are the number
to compare across loaded runs. Each evaluate command writes to a new temporary folder;
the default cohort is simulated (untimed) before the first one; ``--warm`` also runs an
untimed ``evaluate validate --quick`` per tree first (the compiled loop's numba cache,
built once after an install). ``--only NAME ...`` picks commands.

``--baseline REV`` checks out REV (any git revision) in a temporary ``git worktree`` and
times it interleaved with this tree (old, new, old, new, ...), so both see the same load::

    python scripts/bench_cli.py --baseline HEAD~5 --json bench.json
    python scripts/update_times.py bench.json      # the times quoted in README and docs

``--json`` writes every run and the medians; ``scripts/update_times.py`` turns that file
into the times the README, docs/getting-started.md and the reports quote.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name -> (argv after ``emgdz``, expected exit code, target wall s on an idle 2-core machine)
FAST = {
    "help": (["--help"], 0, 0.5),
    "version": (["--version"], 0, 0.5),
    "error_train_data": (["train", "--data", "{tmp}/missing", "--subject", "S1"], 1, 0.5),
    "error_train_model": (["train", "--data", "{tmp}", "--subject", "S1", "--model",
                           "no-such-model"], 1, 0.5),
    "error_evaluate_data": (["evaluate", "--quick", "--data", "{tmp}/missing"], 1, 0.5),
}
QUICK = {
    "evaluate_quick": (["evaluate", "--quick", "--out", "{out}"], 0, 45.0),
    "validate_quick": (["evaluate", "validate", "--quick", "--out", "{out}"], 0, 20.0),
    "thresholds_quick": (["evaluate", "thresholds", "--quick", "--out", "{out}"], 0, 60.0),
}
FULL = {"evaluate_full": (["evaluate", "--out", "{out}"], 0, 180.0)}
#: what ``make test`` runs after the linters (``python -m pytest``, in the tree's root)
TESTS = {"make_test": (["-m", "pytest", "-q", "-p", "no:cacheprovider"], 0, float("inf"))}

#: the default cohort of ``emgdz evaluate`` (cached; simulated once when missing)
_COHORT = ("from emgdz.evaluate import EvalConfig, default_cohort; "
           "c = EvalConfig().resolved(); "
           "default_cohort(c.subjects, c.trials, c.duration, c.seed)")


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _cpu_ticks() -> tuple[int, int] | None:
    """(steal, total) CPU ticks of all cores since boot (``/proc/stat``; None elsewhere).

    Steal is the time a virtual machine's cores were runnable but ran another guest: on
    a shared host it slows every command at once (this project's machine measured 15 to
    30 % steal in one hour and a full run 54 % longer than on the same machine an hour
    and a half before), so each timing records it beside the load."""
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != "cpu" or len(fields) < 9:
        return None
    ticks = [int(v) for v in fields[1:9]]   # user nice system idle iowait irq softirq steal
    return ticks[7], sum(ticks)


def _steal(before: tuple[int, int] | None, after: tuple[int, int] | None) -> float | None:
    """The share of the cores' time stolen between two :func:`_cpu_ticks` readings."""
    if before is None or after is None or after[1] <= before[1]:
        return None
    return round((after[0] - before[0]) / (after[1] - before[1]), 3)


def run_once(src: Path, argv: list[str], code: int, env: dict) -> dict:
    """One timed command: ``{"wall_s", "cpu_s", "steal"}`` (``steal``: the share of the
    machine's core time a hypervisor gave to other guests meanwhile, None where
    ``/proc/stat`` does not tell); a wrong exit code stops the benchmark.

    Parameters
    ----------
    src : Path
        The ``src`` folder of the tree (``PYTHONPATH``).
    argv : list of str
        The arguments after ``emgdz``.
    code : int
        The exit code the command must end with.
    env : dict
        The environment.

    Returns
    -------
    dict
    """
    cmd = argv if argv[:2] == ["-m", "pytest"] else ["-m", "emgdz.cli.app", *argv]
    ticks0, cpu0, t0 = _cpu_ticks(), _children_cpu(), time.perf_counter()
    proc = subprocess.run([sys.executable, *cmd], env={**env, "PYTHONPATH": str(src)},
                          capture_output=True, text=True, cwd=src.parent)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    steal = _steal(ticks0, _cpu_ticks())
    if proc.returncode != code:
        raise SystemExit(f"{src}: emgdz {' '.join(argv)} exited {proc.returncode}, not "
                         f"{code}:\n{proc.stderr[-2000:]}")
    return {"wall_s": round(wall, 3), "cpu_s": round(cpu, 3), "steal": steal}


def _load() -> dict:
    one, five, fifteen = os.getloadavg()
    return {"load_1min": round(one, 2), "load_5min": round(five, 2),
            "load_15min": round(fifteen, 2), "cpus": os.cpu_count()}


def _described(rev: str | None) -> str | None:
    """``main (1b6f33a)``: the revision as given and the commit it named."""
    if rev is None:
        return None
    sha = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", rev],
                         capture_output=True, text=True).stdout.strip()
    return f"{rev} ({sha})" if sha and sha != rev else rev


def _trees(baseline: str | None, stack: contextlib.ExitStack) -> list[tuple[str, Path]]:
    trees = [("new", ROOT / "src")]
    if baseline:
        where = Path(stack.enter_context(tempfile.TemporaryDirectory(
            prefix="emgdz-bench-baseline-"))) / "tree"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(where),
                        baseline], check=True, capture_output=True)
        stack.callback(subprocess.run, ["git", "-C", str(ROOT), "worktree", "remove",
                                        "--force", str(where)], capture_output=True)
        trees.insert(0, ("old", where / "src"))
    return trees


def _compile(src: Path) -> None:
    """Write the bytecode of every module of the tree (``compileall``), as ``pip install``
    does for an installed package and as a first run does where Python may write it.
    Without it a tree whose ``.pyc`` files are missing or stale (a fresh baseline
    worktree; any edited module) is compiled again by every command when
    ``PYTHONDONTWRITEBYTECODE`` is set, as in this project's sandbox: measured here, 0.05
    to 0.1 s more per start-up of the working tree and more for a baseline worktree,
    which is not what a user waits for."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(src)], check=True,
                   capture_output=True)


def _time_set(commands: dict, trees, repeats: int, tmp: Path, env: dict,
              results: dict) -> None:
    for name, (argv, code, target) in commands.items():
        for k in range(repeats):
            for label, src in trees:            # interleaved: a load change hits both
                out = tmp / f"{label}-{name}-{k}"
                args = [a.format(tmp=tmp, out=out) for a in argv]
                r = run_once(src, args, code, env)
                rec = results.setdefault(name, {"argv": argv, "target_s": target})
                rec.setdefault(label, []).append({**r, **_load()})
                steal = "" if r["steal"] is None else f", steal {100 * r['steal']:.0f} %"
                print(f"{name:<20} {label}: {r['wall_s']:8.2f} s wall {r['cpu_s']:8.2f} "
                      f"CPU-s  (load {os.getloadavg()[0]:.1f}{steal})", flush=True)
                if out.exists():
                    shutil.rmtree(out, ignore_errors=True)


def summarise(results: dict) -> dict:
    """Medians per command and tree, and whether each meets its target.

    Parameters
    ----------
    results : dict
        ``{command: {"target_s", tree: [{"wall_s", "cpu_s", ...}, ...]}}``.

    Returns
    -------
    dict
        ``{command: {tree: {"wall_s", "cpu_s", "n"}, "target_s", "meets_target"}}``
        (medians; ``meets_target`` judges the new tree's median wall time).
    """
    out = {}
    for name, rec in results.items():
        s: dict = {"target_s": rec["target_s"], "argv": rec["argv"]}
        for label in ("old", "new"):
            runs = rec.get(label)
            if runs:
                s[label] = {"wall_s": round(statistics.median(r["wall_s"] for r in runs), 3),
                            "cpu_s": round(statistics.median(r["cpu_s"] for r in runs), 3),
                            "n": len(runs)}
        s["meets_target"] = s["new"]["wall_s"] <= rec["target_s"]
        out[name] = s
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", default=None, metavar="REV",
                    help="a git revision timed in the same run (a temporary worktree)")
    ap.add_argument("--repeats", type=int, default=5, help="repeats of the fast commands")
    ap.add_argument("--fast-only", action="store_true",
                    help="only --help, --version and the argument errors")
    ap.add_argument("--full", action="store_true",
                    help="also the full `emgdz evaluate` (minutes)")
    ap.add_argument("--tests", action="store_true",
                    help="also the test suite, as `make test` runs it after the linters "
                         "(minutes; the whole machine)")
    ap.add_argument("--only", nargs="+", default=None,
                    choices=[*FAST, *QUICK, *FULL, *TESTS],
                    help="time only these commands")
    ap.add_argument("--warm", action="store_true",
                    help="first an untimed `evaluate validate --quick` per tree (compiles "
                         "the closed loop's numba cache; needed once after an install)")
    ap.add_argument("--json", type=Path, default=None, help="write the results here")
    ap.add_argument("--note", default="", help="recorded with the results, e.g. the "
                    "machine's state ('loaded: other jobs running')")
    args = ap.parse_args()
    if args.repeats < 1:
        raise SystemExit("--repeats must be >= 1")
    env = dict(os.environ)
    results: dict = {}
    started = datetime.now(UTC).isoformat(timespec="seconds")
    with contextlib.ExitStack() as stack:
        trees = _trees(args.baseline, stack)
        for _, src in trees:    # bytecode as an installed package has it (see _compile)
            _compile(src)
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="emgdz-bench-")))
        def chosen(commands: dict) -> dict:
            return {k: v for k, v in commands.items() if not args.only or k in args.only}

        _time_set(chosen(FAST), trees, args.repeats, tmp, env, results)
        slow = chosen(({} if args.fast_only else dict(QUICK)) | (FULL if args.full else {})
                      | (TESTS if args.tests else {}))
        if slow:
            for label, src in trees:    # untimed: the cohort (and the numba cache)
                subprocess.run([sys.executable, "-c", _COHORT], check=True,
                               env={**env, "PYTHONPATH": str(src)})
                if args.warm:
                    run_once(src, ["evaluate", "validate", "--quick", "--out",
                                   str(tmp / f"warm-{label}")], 0, env)
            _time_set(slow, trees, 1, tmp, env, results)
    doc = {"started": started, "machine": {"platform": platform.platform(),
                                           "python": platform.python_version(),
                                           "cpus": os.cpu_count()},
           "baseline": _described(args.baseline), "note": args.note,
           "summary": summarise(results),
           "runs": results}
    for name, s in doc["summary"].items():
        old = (f"  old {s['old']['wall_s']:.2f} s / {s['old']['cpu_s']:.2f} CPU-s"
               if "old" in s else "")
        print(f"{name:<20} new {s['new']['wall_s']:.2f} s / {s['new']['cpu_s']:.2f} CPU-s"
              f"{old}  target {s['target_s']:g} s: "
              f"{'met' if s['meets_target'] else 'NOT met'}")
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
