# Written by scripts/update_times.py from docs/bench/cli_times.json; do not edit.
# The reports quote the full reproduction's time from here.
full_run:
  command: emgdz evaluate --out runs
  seconds: 338.542
  cpu_seconds: 654.943
  measured: "2026-12-20"
  machine: "2 cores, 1-min load 1.93; 2-core machine, host steal recorded; issue 27 session 2 final tree: LSTM stage-1 patience 6 (same models), human models cached"
