"""Bounded linear-head retraining (Eq. LB, Proposition 1) and the matched-assistance
guarantee (Theorem 1, Appendix B) with its inverse."""

from emgdz.bound.guarantee import P_B_STAR, matched_assistance_bound, threshold_for
from emgdz.bound.retrain import BoundedLinearHead, BoundTrace, l_b

__all__ = ["P_B_STAR", "BoundTrace", "BoundedLinearHead", "l_b", "matched_assistance_bound",
           "threshold_for"]
