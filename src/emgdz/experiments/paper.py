"""What the paper reports (reference facts §6), to print beside our numbers.

Only values the paper states in its text are here; none of them is used by any
computation of emgdz.
"""

#: Average gain of P(M_a) with the dead-zone over no dead-zone, per model (Sec. IV-A-2).
P_MA_GAIN = {"mvlr": 0.38, "nlmap": 0.47, "4hnn": 0.51, "lstm": 0.50, "cnn_lstm": 0.51}
#: Minimum observed P(M_a) with T_dz = 2 L_B* over subjects, joints and models.
P_MA_MIN = 0.97
#: Average PCI with the dead-zone (Sec. IV-C): 4HNN; LSTM and CNN-LSTM (given as one pair).
PCI = {("4hnn", "shoulder_elv"): 2.5, ("4hnn", "elbow_flexion"): 1.5,
       ("lstm", "shoulder_elv"): 3.8, ("lstm", "elbow_flexion"): 2.1,
       ("cnn_lstm", "shoulder_elv"): 3.8, ("cnn_lstm", "elbow_flexion"): 2.1}
#: Mean dead-zone thresholds in experiment 2 (N·m), shoulder and elbow.
T_DZ_MEAN = {"shoulder_elv": 8.12, "elbow_flexion": 5.76}
#: Muscle activation of DZA relative to TR and to DA (%), averaged over subjects and tasks.
ACTIVATION_DZA_VS_TR = -8.9
ACTIVATION_DZA_VS_DA = -6.0
#: Qualitative results of experiment 2.
ISJ_ORDER = "DZA comparable to TR; DA least smooth (highest ISJ in 4 of 5 subjects)"
#: Training times on the authors' setup.
TRAINING_TIME = "4HNN under 5 min; LSTM and CNN-LSTM over 45 min"
