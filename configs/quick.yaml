# usage: emgdz evaluate --config configs/quick.yaml
#
# What `emgdz evaluate --quick` does, written out: a reduced run for a first look, not the
# paper's numbers. Same run folder as `emgdz evaluate --quick`.
evaluate:
  # The reduced protocol: names the run folder `...-quick-...`, marks the report as reduced,
  # and the validation of the simulated human (`emgdz evaluate validate`) simulates 1 subject
  # instead of 3; the threshold study (`emgdz evaluate thresholds --quick`) trains its
  # task-shift models for MVLR, NLMap and 4HNN only (its report says so).
  quick: true
  subjects: 4                  # experiment 1 (the paper: 17)
  trials: 10                   # per subject, 3 train / 7 test, as in the full run
  duration: 15.0               # s per random-tracking trial (the paper: 30)
  models: [mvlr, nlmap, 4hnn, lstm, cnn_lstm]   # all five, as in the full run
  assist_subjects: 2           # experiment 2 (the paper: 5)
  assist_tasks: [ptt, ltt, rr, pp]
