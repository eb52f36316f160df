# Written by scripts/update_times.py from docs/bench/cli_times.json; do not edit.
# The reports quote the full reproduction's time from here.
full_run:
  command: emgdz evaluate --out runs
  seconds: 291.927
  cpu_seconds: 567.202
  measured: "2026-12-20"
  machine: "2 cores, 1-min load 1.92; 2-core machine, host steal recorded; issue 27 session 2 final tree: stage-1 patience 6/9/6 for LSTM/CNN-LSTM/4HNN (same models), human models cached, ETA after each worker's first task"
