"""Control: modulation strategies (DZ, DA, SCA, TR), low-level PI + gravity compensation."""

from emgdz.control.modulation import STRATEGIES, DeadZone, Direct, Scaled, Transparent, strategy

__all__ = ["STRATEGIES", "DeadZone", "Direct", "Scaled", "Transparent", "strategy"]
