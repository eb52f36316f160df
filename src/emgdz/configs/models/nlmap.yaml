# Nonlinear mapping (Quesada et al. 2025): per-muscle exponential EMG-to-activation shape.
family: nlmap
delay: 0.1
max_epochs: 100
lr: 0.01
