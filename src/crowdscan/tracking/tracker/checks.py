"""Range checks shared by the tracker components' parameter tables."""

from __future__ import annotations

import math
from typing import Literal

from crowdscan.params import check, non_negative, positive

__all__ = ["MAX_Q", "MAX_SIGMA", "MAX_VELOCITY_VAR", "bounded", "fraction", "non_negative",
           "positive"]


def fraction(params: object, name: str, interval: Literal["(0, 1)", "(0, 1]", "[0, 1]"]
             ) -> None:
    """Refuse a field of ``params`` outside ``interval`` (a probability, open or closed)."""
    value = getattr(params, name)
    low_ok = value >= 0.0 if interval[0] == "[" else value > 0.0
    high_ok = value <= 1.0 if interval[-1] == "]" else value < 1.0
    check(low_ok and high_ok, f"{name} = {value} must be in {interval}")


#: Upper bounds of the filter's noise parameters: beyond them a Kalman filter of
#: walking people no longer models anything (a velocity that may jump by metres per
#: second each frame, a foot anywhere within 10 m), and far beyond them its
#: covariances overflow (``q = 1e308`` gave numpy overflow warnings and no tracks).
MAX_Q = 100.0           # m² s⁻³, the constant-velocity model's spectral density
MAX_SIGMA = 10.0        # m, any measurement or offset standard deviation
MAX_VELOCITY_VAR = 100.0  # m² s⁻², a new track's velocity variance (10 m/s std)


def bounded(params: object, high: float, unit: str, *names: str) -> None:
    """Refuse a field of ``params`` outside ``(0, high]`` (the filter diverges past ``high``)."""
    for name in names:
        value = getattr(params, name)
        check(math.isfinite(value) and 0 < value <= high,
              f"{name} = {value} must be in (0, {high:g}] {unit}: beyond it the filter "
              f"diverges")
