# 1-D convolutions over a 200-ms EMG window, an LSTM, a fully connected tanh layer.
family: cnn_lstm
delay: 0.1
window: 0.2
hidden: 32
max_epochs: 80
