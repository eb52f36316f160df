"""Benchmark: issue 13's paper-scale timings, wall clock of the real commands, this source
tree against a reference source tree in the same run (medians of repeats, ratios).

Timed, each in a fresh output folder, the default cohort already cached (it is simulated
first when missing, and that is not timed):

* ``exp12``: ``emgdz evaluate guarantee`` then ``emgdz evaluate assistance`` (the issue's
  "experiments 1 and 2 at paper scale, default options"; target <= 4 min together);
* ``robustness``: ``emgdz evaluate robustness`` (target <= 3 min);
* ``cohort``: ``emgdz simulate cohort --subjects 17 --trials 10`` (target <= 30 s).

Each command runs as a subprocess of the given source tree (``PYTHONPATH=<src>``), so the
reference can be any checkout, e.g. ``git worktree add --detach ../base <commit>``::

    python scripts/bench_evaluate.py --what exp12 robustness --reference ../base/src

The machine must be otherwise idle: on 2 cores, a second computation changes every number.
The compiled loop's cache is warmed for each tree by one short run before timing.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

COMMANDS = {
    "exp12": [["evaluate", "guarantee"], ["evaluate", "assistance"]],
    "robustness": [["evaluate", "robustness"]],
    "cohort": [["simulate", "cohort", "--subjects", "17", "--trials", "10"]],
}


#: the default cohort of ``emgdz evaluate`` (cached; simulated once when missing)
_COHORT = ("from emgdz.evaluate import EvalConfig, default_cohort; "
           "c = EvalConfig().resolved(); "
           "print(default_cohort(c.subjects, c.trials, c.duration, c.seed))")


def _run(src: Path, args: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "emgdz.cli.app", *args],
                          env={**env, "PYTHONPATH": str(src)}, capture_output=True,
                          text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        raise SystemExit(f"{src}: emgdz {' '.join(args)} failed (exit {proc.returncode}):\n"
                         f"{proc.stderr[-2000:]}")
    return wall


def time_once(src: Path, what: str, tmp: Path, env: dict, k: int, label: str
              ) -> list[float]:
    """Wall times (s) of the commands of ``what``, each writing to its own new folder."""
    out = []
    for i, cmd in enumerate(COMMANDS[what]):
        dest = tmp / f"{label}-{what}-{k}-{i}"
        out.append(_run(src, cmd + ["--out", str(dest)], env))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--what", nargs="+", choices=sorted(COMMANDS), default=["exp12"])
    ap.add_argument("--reference", type=Path, default=None,
                    help="another source tree (its src/ folder) timed in the same run")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    ap.add_argument("--keep", type=Path, default=None,
                    help="write the runs into this new folder and keep them (to compare "
                         "their tables); default: a temporary folder")
    args = ap.parse_args()
    trees = [("new", HERE)] + ([("reference", args.reference.resolve())]
                               if args.reference else [])
    for _, src in trees:
        if not (src / "emgdz" / "__init__.py").is_file():
            raise SystemExit(f"{src}: not a source tree (no emgdz/__init__.py)")
    env = dict(os.environ)
    results: dict = {}
    if args.keep is not None and args.keep.exists():
        raise SystemExit(f"{args.keep}: exists; --keep needs a new folder")
    with (contextlib.nullcontext(str(args.keep)) if args.keep
          else tempfile.TemporaryDirectory(prefix="emgdz-bench-evaluate-")) as tmp:
        tmp = Path(tmp)
        tmp.mkdir(parents=True, exist_ok=True)
        for name, src in trees:       # warm the numba cache; simulate the default cohort
            _run(src, ["evaluate", "--quick", "--out", str(tmp / f"warm-{name}")], env)
            subprocess.run([sys.executable, "-c", _COHORT], env={**env, "PYTHONPATH": str(src)},
                           check=True)
        for what in args.what:
            for k in range(args.repeats):
                for name, src in trees:   # interleaved, so drifts hit both alike
                    walls = time_once(src, what, tmp, env, k, name)
                    results.setdefault(what, {}).setdefault(name, []).append(walls)
                    print(f"{what} {name} #{k + 1}: " + " + ".join(f"{w:.1f}" for w in walls)
                          + f" = {sum(walls):.1f} s", flush=True)
    summary = {}
    for what, by in results.items():
        med = {name: statistics.median(sum(w) for w in runs) for name, runs in by.items()}
        summary[what] = {"median_s": med, "runs": by}
        line = f"{what}: new {med['new']:.1f} s"
        if "reference" in med:
            line += f", reference {med['reference']:.1f} s ({med['reference'] / med['new']:.2f}x)"
        print(line)
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
