# Written by scripts/update_times.py from docs/bench/cli_times.json; do not edit.
# The reports quote the full reproduction's time from here.
full_run:
  command: emgdz evaluate --out runs
  seconds: 232.906
  cpu_seconds: 452.538
  measured: "2026-12-20"
  machine: "2 cores, 1-min load 2.09; idle 2-core machine; issue 27: one layout per figure, sweeps beside each other, quick task shift on the fast families, the CLI registry; typer 0.29.4 and plain help, both since changed"
