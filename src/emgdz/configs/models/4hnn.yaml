# Four hidden layers of 32 tanh units (paper Sec. III-B-3).
family: 4hnn
delay: 0.1
hidden: 32
max_epochs: 150
# Stage-1 patience stays at the default 12: with 6, experiment 1's 17 subjects x 2
# envelope kinds keep the same best epoch, so the same model, in 34/34
# (scripts/patience_study.py), but the threshold study's task-shift models of S1 and S4
# (--quick, load removed) stop on an earlier best epoch, other models.
