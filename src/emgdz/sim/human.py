"""Human motor control: the torque a subject produces to follow a task.

The model follows the impedance-control view of human motor learning (Burdet et al. 2001,
Nature 414; Franklin et al. 2008, J Neurosci 28:11165) with the delays of
Kawato's feedback-error scheme (Kawato 1999, Curr Opin Neurobiol 9:718):

    τ_h(t) = τ_cmd(t − d_emd) + τ_imp(t)

* **Neural command** τ_cmd, computed at t and producing force d_emd later (the
  electromechanical delay, EMG leads torque):

  - *feedforward*: inverse dynamics of an internal model of the arm and the held load
    (the subject's own parameters with a per-subject error) at the reference
    ``ref(t + d_emd)`` (the subject anticipates the displayed target), minus the
    interaction torque the robot is *expected* to give, learnt online by a normalised LMS
    on state features of the reference (1, q̇, q̈, and the gravity-like posture terms
    sin/cos q1, sin/cos(q1+q2)) with time constant ``adapt_tau``: slow adaptation to
    consistent assistance or resistance, the robot "as last experienced". People adapt to
    velocity- and position-dependent force fields alike (Shadmehr & Mussa-Ivaldi 1994,
    J Neurosci 14:3208), so both kinds of features are learnable;
  - *voluntary feedback* on the error sensed with neural delay ``d_fb`` (50-100 ms);
  - *signal-dependent motor noise* (Harris & Wolpert 1998, Nature 394): low-pass noise
    with std ``noise_const + noise_gain·|τ_cmd|``;
  - saturated to the muscles' capacity at the current posture.

* **Intrinsic impedance** τ_imp (no delay): stiffness and damping towards the reference
  that rise with co-contraction c (short-range muscle stiffness; Franklin et al. 2008).
  It is produced by the muscles' mechanics, not by EMG-visible drive.

* **Co-contraction** c rises with tracking error and with *unexpected* interaction torque
  (|τ_i − τ̂_i|), first order with a fast rise and slow decay; it enters the muscles' load
  sharing (:mod:`emgdz.sim.muscles`) and so the EMG.

The same model and parameters serve every control condition.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class HumanParams:
    """Motor-control parameters (ASSUMED values within the cited literature's ranges)."""

    emd: float = 0.1              # s, electromechanical delay (facts §2)
    fb_delay: float = 0.06        # s, neural feedback delay (50-100 ms)
    fb_omega: float = 2.5         # rad/s, voluntary feedback bandwidth (K = I w^2)
    # Joint stiffness K = k0 + k1 c / c_max (N·m/rad, shoulder, elbow): postural arm
    # stiffness of the order of 10-40 N·m/rad rising with co-contraction (Mussa-Ivaldi et al.
    # 1985; Gomi & Osu 1998). It must exceed the gravitational "negative stiffness" of the
    # forearm held above horizontal with 1.5 kg (about 8 N·m/rad) to be stable.
    imp_k0: tuple[float, float] = (10.0, 8.0)
    imp_k1: tuple[float, float] = (30.0, 18.0)
    imp_zeta: float = 0.6         # damping ratio of the impedance, B = 2 zeta sqrt(K I)
    c_base: float = 0.04          # baseline co-contraction
    c_max: float = 0.35
    c_err_gain: float = 0.5       # per rad of tracking error
    c_int_gain: float = 0.012     # per N·m of unexpected interaction torque
    c_rise: float = 0.15          # s
    c_decay: float = 1.0          # s
    adapt_tau: float = 3.0        # s, feedforward adaptation time constant
    noise_gain: float = 0.04      # signal-dependent motor noise (fraction of |τ_cmd|)
    noise_const: float = 0.05     # N·m
    noise_tau: float = 0.03       # s, motor noise correlation time
    model_error: float = 0.05     # relative error of the internal arm model (per subject)
