# usage: emgdz evaluate assistance --config configs/assistance.yaml
#
# Experiment 2 alone (paper Sec. IV-B; reference/facts.md §6), at the paper's threshold
# rule: for each subject the 4HNN is trained on 3 random-tracking trials of 30 s (viscous
# mode) and the dead-zone uses T_dz = 2 L_B* per joint; conditions DZA, DA (T_dz = 0),
# TR (tau_r = 0) and SCA on PTT, LTT, RR and PP. These are the defaults: the same run
# folder as `emgdz evaluate assistance`. The paper's resulting mean thresholds (8.12 N·m
# shoulder, 5.76 N·m elbow) are compared in the report; DZA at those fixed thresholds is
# not a setting yet (see configs/README.md).
evaluate:
  quick: false
  assist_subjects: 5           # "5 healthy subjects"
  assist_tasks: [ptt, ltt, rr, pp]
  duration: 30.0               # s per training trial ("each trajectory lasted 30 seconds")
models:
  4hnn:
    # delta of the bound L_B* (holds with probability at least 1 - delta): T_dz = 2 L_B*
    # grows as delta shrinks. 0.05 is the package default; the paper does not state it.
    delta: 0.05
