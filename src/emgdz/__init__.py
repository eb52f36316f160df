"""emgdz: EMG-driven assistive exoskeleton control with a provable matched-assistance guarantee.

The method follows Hoang et al., *General Performance Guarantee for Human Torque
Estimation-Based Task-Agnostic Assistive Exoskeleton Control*: an EMG-to-torque model
with a linear output head is retrained under the generalisation bound L_B(k) (Eq. LB),
and its estimate is modulated by a dead-zone of threshold T_dz = 2 L_B* (Eq. dz), which
guarantees P(M_a) >= 0.89 (Theorem 1, Eq. Pb*) under the paper's assumptions.
"""

from __future__ import annotations

import logging

__version__ = "0.1.0"

logger = logging.getLogger("emgdz")
logger.addHandler(logging.NullHandler())

__all__ = ["__version__", "logger"]
