"""The numba decorator for allocation-free numeric functions (environment and engine core).

``hot`` compiles with ``cache=True`` and without numba's reference counting
(``_nrt=False``): a function that takes arrays but never allocates one does not need it,
and the atomic increments and decrements it would otherwise emit around every call cost
more than the arithmetic (they also block inlining and hoisting). Functions that allocate
arrays (the flight loop) use plain ``njit(cache=True)``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

from numba import njit

F = TypeVar("F", bound=Callable[..., Any])
_OPTIONS: dict[str, Any] = {"cache": True, "_nrt": False}


def hot(fn: F) -> F:
    """Compile ``fn`` with numba (cached, no reference counting); see the module docstring."""
    compiled: F = njit(**_OPTIONS)(fn)
    return compiled
