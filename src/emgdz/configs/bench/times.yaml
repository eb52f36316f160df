# Written by scripts/update_times.py from docs/bench/cli_times.json; do not edit.
# The reports quote the full reproduction's time from here.
full_run:
  command: emgdz evaluate --out runs
  seconds: 240.449
  cpu_seconds: 468.493
  measured: "2026-12-20"
  machine: "2 cores, 1-min load 1.92; idle 2-core machine (a faster state of it than the 06:22 run); issue 27 final tree: one layout per figure, sweeps beside each other, quick task shift on the fast families, the CLI registry, typer 0.26.8"
