# Four hidden layers of 32 tanh units (paper Sec. III-B-3).
family: 4hnn
delay: 0.1
hidden: 32
max_epochs: 150
# Stage 1 stops after 6 epochs without a better validation loss (the default 12 ran on
# for nothing: with 6, experiment 1's 17 subjects x 2 envelope kinds stop on the same best
# epoch, so give the same model, in 34/34; scripts/patience_study.py).
patience: 6
