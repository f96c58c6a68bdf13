"""What happens to a particle that leaves the search range (the toolbox's ``posmaskmeth``).

Each handler is a small function ``handler(pos, vel, lower, upper) -> None`` that changes
``pos`` (and ``vel`` for bounce) in place, component by component: a coordinate below
``lower`` or above ``upper`` is treated on its own, the other coordinates are left alone.

- ``none``: nothing (the original Eberhart-Kennedy PSO; particles may leave the range).
- ``saturate``: the coordinate sticks to the bound it crossed.
- ``wrap``: the coordinate jumps to the opposite bound.
- ``bounce``: the coordinate stops at the bound it crossed and its velocity reverses
  (the toolbox's default, used throughout the seed).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError

Array = NDArray[np.float64]
BoundaryHandler = Callable[[Array, Array, Array, Array], None]


def boundary_none(pos: Array, vel: Array, lower: Array, upper: Array) -> None:
    """Leave positions as they are."""


def saturate(pos: Array, vel: Array, lower: Array, upper: Array) -> None:
    """Clip each out-of-range coordinate to the bound it crossed."""
    np.maximum(pos, lower, out=pos)
    np.minimum(pos, upper, out=pos)


def wrap(pos: Array, vel: Array, lower: Array, upper: Array) -> None:
    """Move each out-of-range coordinate to the opposite bound."""
    below = pos < lower
    above = pos > upper
    np.copyto(pos, np.broadcast_to(upper, pos.shape), where=below)
    np.copyto(pos, np.broadcast_to(lower, pos.shape), where=above)


def bounce(pos: Array, vel: Array, lower: Array, upper: Array) -> None:
    """Stop each out-of-range coordinate at its bound and reverse that velocity component."""
    outside = pos < lower
    outside |= pos > upper
    if outside.any():
        np.maximum(pos, lower, out=pos)
        np.minimum(pos, upper, out=pos)
        np.negative(vel, out=vel, where=outside)


BOUNDARIES: dict[str, BoundaryHandler] = {
    "none": boundary_none,
    "saturate": saturate,
    "wrap": wrap,
    "bounce": bounce,
}


def get_boundary(name: str) -> BoundaryHandler:
    """Return the handler called ``name``, or raise :class:`MplcliError`."""
    try:
        return BOUNDARIES[name.lower()]
    except KeyError:
        raise MplcliError(
            f"unknown boundary method {name!r}; expected one of {', '.join(BOUNDARIES)}"
        ) from None
