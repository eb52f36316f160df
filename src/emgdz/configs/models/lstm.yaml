# LSTM block over a 200-ms EMG window, then a fully connected tanh layer.
family: lstm
delay: 0.1
window: 0.2
hidden: 32
max_epochs: 80
