# 1-D convolutions over a 200-ms EMG window, an LSTM, a fully connected tanh layer.
family: cnn_lstm
delay: 0.1
window: 0.2
hidden: 32
max_epochs: 80
# Stage 1 stops after 9 epochs without a better validation loss (the default 12 ran on
# for nothing: with 9, experiment 1's 17 subjects x 2 envelope kinds stop on the same best
# epoch, so give the same model, in 34/34; scripts/patience_study.py).
patience: 9
