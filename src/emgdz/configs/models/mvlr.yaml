# Multivariate linear regression (Camardella et al. 2021): h(x) = [x(t - delay), 1].
family: mvlr
delay: 0.1        # s, electromechanical delay used by the lab (facts §2)
max_epochs: 60    # stage 1 only sets the initial head; the bound retrains it
