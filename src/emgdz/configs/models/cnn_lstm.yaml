# 1-D convolutions over a 200-ms EMG window, an LSTM, a fully connected tanh layer.
family: cnn_lstm
delay: 0.1
window: 0.2
hidden: 32
max_epochs: 80
# Stage-1 patience stays at the default 12: with 9, experiment 1's 17 subjects x 2
# envelope kinds keep the same best epoch, so the same model, in 34/34
# (scripts/patience_study.py), but the --quick cohort's S3 stops at epoch 16 and keeps
# epoch 7 instead of epoch 26, a worse model.
