"""The per-scanner state lookup both background models share."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, TypeVar

from crowdscan.errors import InputError, where
from crowdscan.types import Scan, Scanner


class _HasScanner(Protocol):
    scanner: Scanner


S = TypeVar("S", bound=_HasScanner)


def scanner_state(states: Mapping[str, S], scan: Scan) -> S:
    """The state of ``scan``'s scanner; an unknown scanner or a changed beam count → InputError."""
    try:
        state = states[scan.scanner.name]
    except KeyError:
        raise InputError(f"{where(topic=scan.scanner.name, index=scan.index)}"
                         f"scanner not known to the background model "
                         f"(known: {', '.join(states)})") from None
    if scan.ranges.shape[0] != state.scanner.n_beams:
        raise InputError(f"{where(topic=scan.scanner.name, index=scan.index)}"
                         f"{scan.ranges.shape[0]} beams, expected {state.scanner.n_beams}")
    return state
