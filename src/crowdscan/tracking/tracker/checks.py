"""Range checks shared by the tracker components' parameter tables."""

from __future__ import annotations

import math
from typing import Literal

from crowdscan.params import check


def positive(params: object, *names: str) -> None:
    """Refuse (:class:`~crowdscan.errors.ConfigError`) a field of ``params`` not finite and > 0."""
    for name in names:
        value = getattr(params, name)
        check(math.isfinite(value) and value > 0, f"{name} = {value} must be > 0")


def non_negative(params: object, *names: str) -> None:
    """Refuse a field of ``params`` that is not finite and >= 0."""
    for name in names:
        value = getattr(params, name)
        check(math.isfinite(value) and value >= 0, f"{name} = {value} must be >= 0")


def fraction(params: object, name: str, interval: Literal["(0, 1)", "(0, 1]", "[0, 1]"]
             ) -> None:
    """Refuse a field of ``params`` outside ``interval`` (a probability, open or closed)."""
    value = getattr(params, name)
    low_ok = value >= 0.0 if interval[0] == "[" else value > 0.0
    high_ok = value <= 1.0 if interval[-1] == "]" else value < 1.0
    check(low_ok and high_ok, f"{name} = {value} must be in {interval}")
