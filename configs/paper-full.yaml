# usage: emgdz evaluate --config configs/paper-full.yaml
#
# The paper's full protocol, both experiments, written out. These are the packaged
# defaults, so this runs (and resumes in) the same run folder as a plain `emgdz evaluate`;
# copy the file and edit a value to run a variant. Precedence: defaults < command-line
# options < --config < --set, so a key written here wins over its option (--subjects,
# --models, --quick); seed, data, executor and jobs are left to the options.
evaluate:
  quick: false                 # the full protocol (configs/quick.yaml is the reduced one)
  # Experiment 1 (paper Sec. IV-A "Participant and task" and "Evaluation of generalization
  # guarantee"; reference/facts.md §6): the 17-subject multi-joint dataset, 10 trials per
  # subject, 3 for training and 7 for testing.
  subjects: 17
  trials: 10
  # Seconds per random-tracking trial: the simulated cohort's trials (the public dataset's
  # last about 29 s, facts.md §1) and experiment 2's three training trials ("each
  # trajectory lasted 30 seconds", Sec. IV-B). With --data, experiment 1 reads the
  # dataset's own trials and only experiment 2 uses this.
  duration: 30.0
  # The five EMG-to-torque models of Sec. IV-A-2 (MVLR, NLMap, 4HNN, LSTM, CNN-LSTM).
  models: [mvlr, nlmap, 4hnn, lstm, cnn_lstm]
  # Experiment 1's EMG envelopes: causal first (what an online controller can compute; the
  # primary results and figures), then zero-phase (the lab's offline filtfilt, facts.md §2).
  # Not a setting of the paper, which uses the lab's processed EMG.
  envelopes: [causal, zero-phase]
  # Experiment 2 (Sec. IV-B): 5 subjects, the four test tasks PTT, LTT, RR, PP; the 4HNN
  # with T_dz = 2 L_B* per subject and joint.
  assist_subjects: 5
  assist_tasks: [ptt, ltt, rr, pp]
