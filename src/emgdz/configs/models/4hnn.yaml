# Four hidden layers of 32 tanh units (paper Sec. III-B-3).
family: 4hnn
delay: 0.1
hidden: 32
max_epochs: 150
