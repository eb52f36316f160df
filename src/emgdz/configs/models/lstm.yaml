# LSTM block over a 200-ms EMG window, then a fully connected tanh layer.
family: lstm
delay: 0.1
window: 0.2
hidden: 32
max_epochs: 80
# Stage 1 stops after 6 epochs without a better validation loss (the default 12 ran on
# for nothing: with 6, experiment 1's 17 subjects x 2 envelope kinds stop on the same best
# epoch, so give the same model, in 34/34 (scripts/patience_study.py), and so do the
# --quick cohort's 4 subjects).
patience: 6
