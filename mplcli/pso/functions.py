"""Test functions in their standard forms, vectorized: ``f(X)`` with ``X`` of shape (m, dims).

Use :func:`make_function` to get a cost by name (the CLI's ``FUNCTION``); the moving
functions are in :mod:`mplcli.pso.dynamic` and are listed here too.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError
from mplcli.pso import dynamic

Array = NDArray[np.float64]


def schaffer_f6(x: Array) -> Array:
    """Schaffer f6 (the seed's formula), with ``r^2`` the sum of squares over all dims.

    ``0.5 + (sin^2 sqrt(r^2) - 0.5) / (1 + 0.001 r^2)^2``; minimum 0 at the origin.
    """
    r2 = np.einsum("ij,ij->i", x, x)
    return 0.5 + (np.sin(np.sqrt(r2)) ** 2 - 0.5) / (1.0 + 0.001 * r2) ** 2


def sphere(x: Array) -> Array:
    """Sphere (the toolbox's ``NDparabola``): ``sum x_i^2``; minimum 0 at the origin."""
    return np.einsum("ij,ij->i", x, x)


def rosenbrock(x: Array) -> Array:
    """Rosenbrock: ``sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2``; minimum 0 at all ones."""
    head, tail = x[:, :-1], x[:, 1:]
    return np.sum(100.0 * (tail - head**2) ** 2 + (1.0 - head) ** 2, axis=1)


def rastrigin(x: Array) -> Array:
    """Rastrigin: ``10 n + sum (x_i^2 - 10 cos 2 pi x_i)``; minimum 0 at the origin."""
    return 10.0 * x.shape[1] + np.sum(x**2 - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


def griewank(x: Array) -> Array:
    """Griewank: ``1 + sum x_i^2 / 4000 - prod cos(x_i / sqrt(i))``; minimum 0 at 0."""
    i = np.sqrt(np.arange(1, x.shape[1] + 1, dtype=float))
    return 1.0 + np.sum(x**2, axis=1) / 4000.0 - np.prod(np.cos(x / i), axis=1)


def ackley(x: Array) -> Array:
    """Ackley: ``-20 exp(-0.2 sqrt(mean x^2)) - exp(mean cos 2 pi x) + 20 + e``; min 0 at 0."""
    a = -20.0 * np.exp(-0.2 * np.sqrt(np.mean(x**2, axis=1)))
    return a - np.exp(np.mean(np.cos(2.0 * np.pi * x), axis=1)) + 20.0 + math.e


def alpine(x: Array) -> Array:
    """Alpine no. 1: ``sum |x_i sin x_i + 0.1 x_i|``; minimum 0 at the origin."""
    return np.sum(np.abs(x * np.sin(x) + 0.1 * x), axis=1)


def dejong_f2(x: Array) -> Array:
    """De Jong f2 (2-D Rosenbrock): ``100 (x1^2 - x2)^2 + (1 - x1)^2``; minimum 0 at (1, 1)."""
    return 100.0 * (x[:, 0] ** 2 - x[:, 1]) ** 2 + (1.0 - x[:, 0]) ** 2


def dejong_f3(x: Array) -> Array:
    """De Jong f3 (step): ``sum floor(x_i)``; the minimum lies on the lower bound."""
    return np.sum(np.floor(x), axis=1)


def dejong_f4(x: Array) -> Array:
    """De Jong f4 (quartic) without its Gaussian noise term: ``sum i x_i^4``; min 0 at 0.

    The noise is left out so that runs repeat exactly and the tracker is not triggered by it.
    """
    i = np.arange(1, x.shape[1] + 1, dtype=float)
    return np.sum(i * x**4, axis=1)


_FOX_A = np.array(
    [
        [-32.0, -16.0, 0.0, 16.0, 32.0] * 5,
        [v for v in (-32.0, -16.0, 0.0, 16.0, 32.0) for _ in range(5)],
    ]
)


def foxholes(x: Array) -> Array:
    """Shekel's foxholes (De Jong f5), 2-D.

    ``1 / (1/500 + sum_j 1 / (j + sum_i (x_i - a_ij)^6))`` over 25 holes on a 5 x 5 grid of
    spacing 16; minimum about 0.998004 at (-32, -32).
    """
    diff = x[:, :, None] - _FOX_A[None, :, :]
    inner = np.arange(1, 26, dtype=float) + np.sum(diff**6, axis=1)
    return 1.0 / (1.0 / 500.0 + np.sum(1.0 / inner, axis=1))


def tripod(x: Array) -> Array:
    """Tripod, 2-D: three flat legs; minimum 0 at (0, -50).

    ``p(x2) (1 + p(x1)) + |x1 + 50 p(x2) (1 - 2 p(x1))| + |x2 + 50 (1 - 2 p(x2))|`` with
    ``p(u) = 1`` for ``u >= 0`` and 0 otherwise.
    """
    p1 = (x[:, 0] >= 0).astype(float)
    p2 = (x[:, 1] >= 0).astype(float)
    return (
        p2 * (1.0 + p1)
        + np.abs(x[:, 0] + 50.0 * p2 * (1.0 - 2.0 * p1))
        + np.abs(x[:, 1] + 50.0 * (1.0 - 2.0 * p2))
    )


@dataclass(frozen=True)
class FunctionInfo:
    """A named test function.

    Attributes
    ----------
    name
        CLI name.
    summary
        One line for help texts.
    make
        ``make(dims)`` returns a fresh cost (a new object for the stateful moving ones).
    fixed_dims
        The only dimension count it is defined for, or None for any.
    minimum
        Known global minimum value (None if it depends on the range or moves).
    standard_range
        The literature's usual search range per dimension (the CLI default is the
        toolbox's -100..100 for every function).
    """

    name: str
    summary: str
    make: Callable[[int], Callable[[Array], Array]]
    fixed_dims: int | None = None
    minimum: float | None = 0.0
    standard_range: tuple[float, float] = (-100.0, 100.0)


def _static(f: Callable[[Array], Array]) -> Callable[[int], Callable[[Array], Array]]:
    return lambda dims: f


FUNCTIONS: dict[str, FunctionInfo] = {
    info.name: info
    for info in (
        FunctionInfo("f6", "Schaffer f6, min 0 at 0", _static(schaffer_f6)),
        FunctionInfo("sphere", "sum of squares, min 0 at 0", _static(sphere), None, 0.0),
        FunctionInfo("rosenbrock", "Rosenbrock valley, min 0 at 1", _static(rosenbrock)),
        FunctionInfo(
            "rastrigin", "Rastrigin, min 0 at 0", _static(rastrigin), None, 0.0, (-5.12, 5.12)
        ),
        FunctionInfo("griewank", "Griewank, min 0 at 0", _static(griewank), None, 0.0, (-600, 600)),
        FunctionInfo("ackley", "Ackley, min 0 at 0", _static(ackley), None, 0.0, (-32.768, 32.768)),
        FunctionInfo("alpine", "Alpine no. 1, min 0 at 0", _static(alpine), None, 0.0, (-10, 10)),
        FunctionInfo(
            "dejong_f2", "De Jong f2 (2-D Rosenbrock)", _static(dejong_f2), 2, 0.0, (-2.048, 2.048)
        ),
        FunctionInfo(
            "dejong_f3", "De Jong f3 (step)", _static(dejong_f3), None, None, (-5.12, 5.12)
        ),
        FunctionInfo(
            "dejong_f4",
            "De Jong f4 (quartic, no noise)",
            _static(dejong_f4),
            None,
            0.0,
            (-1.28, 1.28),
        ),
        FunctionInfo(
            "foxholes",
            "Shekel's foxholes (2-D)",
            _static(foxholes),
            2,
            0.998003838,
            (-65.536, 65.536),
        ),
        FunctionInfo("tripod", "tripod (2-D), min 0 at (0, -50)", _static(tripod), 2, 0.0),
        FunctionInfo("f6_linear", "f6 moving along a line", lambda d: dynamic.f6_linear(), 2, 0.0),
        FunctionInfo(
            "f6_spiral", "f6 moving out on a Fermat spiral", lambda d: dynamic.f6_spiral(), 2, 0.0
        ),
        FunctionInfo(
            "f6_bubbles",
            "two f6 bubbles, amplitudes out of phase",
            lambda d: dynamic.f6_bubbles(),
            2,
            None,
        ),
        FunctionInfo(
            "f6_bubbles_circling",
            "two f6 bubbles circling each other",
            lambda d: dynamic.f6_bubbles(circling=True),
            2,
            None,
        ),
    )
}

#: Toolbox file names (``pso('NDparabola', ...)``) accepted as aliases.
ALIASES: dict[str, str] = {
    "ndparabola": "sphere",
    "parabola": "sphere",
    "schaffer": "f6",
    "foxhole": "foxholes",
    "shekel": "foxholes",
    "f6_linear_dyn": "f6_linear",
    "f6_spiral_dyn": "f6_spiral",
    "f6_bubbles_dyn": "f6_bubbles",
}


def function_info(name: str) -> FunctionInfo:
    """Return the :class:`FunctionInfo` called ``name`` (case-insensitive, aliases allowed)."""
    key = name.strip().lower()
    key = ALIASES.get(key, key)
    if key not in FUNCTIONS:
        raise MplcliError(f"unknown test function {name!r}; expected one of {', '.join(FUNCTIONS)}")
    return FUNCTIONS[key]


def make_function(name: str, dims: int) -> Callable[[Array], Array]:
    """Return the cost called ``name`` for ``dims`` dimensions, or raise :class:`MplcliError`."""
    info = function_info(name)
    if info.fixed_dims is not None and dims != info.fixed_dims:
        raise MplcliError(
            f"test function {info.name!r} is defined for {info.fixed_dims} dimensions only,"
            f" not --dims {dims}"
        )
    if info.name == "rosenbrock" and dims < 2:
        raise MplcliError("test function 'rosenbrock' needs at least 2 dimensions")
    return info.make(dims)
