"""Local targeting of a swarm's best particle: Gauss-Newton steps on the touchdown.

Near a solution the PSO spends most of its flights on the last metres: from within 10 m
and 5 m/s of the goal to within 1 m and 1 m/s took a warm-started swarm a median of about
65 epochs (1,560 flights). The touchdown is a smooth function of the 25 controls there
(the engine locates every event's crossing, so the end point does not jump with the step
grid), and hitting it is a targeting problem: six conditions (north, east and altitude
offsets from the target, m; the touchdown's north and east speeds, m/s, aimed at 0; its
down speed, aimed at ``descent_mps``) in 25 unknowns. :func:`polish` solves it in the
least-squares sense with :func:`scipy.optimize.least_squares` (the trust-region reflective
method, which keeps every control inside its box), the Jacobian by forward differences
flown as one engine batch (one flight per control). A seventh residual keeps the parafoil
bank inside the cost's limit (``bank_weight`` per degree beyond it): the bank ramps of the
steering events can pass the limit within a segment.

The campaign's own cost decides: every flight of an attempt is scored by it, and the
attempt stops at the first flight at the goal. An attempt is deterministic (no random
numbers), so a state's result still depends only on its seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from mplcli.campaign.config import PolishSettings

Array = NDArray[np.float64]
#: ``fly(X)`` for ``X`` of shape ``(n, dims)``: residuals ``(n, m)`` (the first three the
#: position miss in metres), the campaign's costs ``(n,)``.
Flyer = Callable[[Array], tuple[Array, Array]]
#: What a failed flight's residuals read (finite, so the least-squares model stays usable).
FAILED_RESIDUAL = 1e6


class _Stop(Exception):
    """Ends an attempt from inside the solver: the goal was met or the flights ran out."""


@dataclass(frozen=True)
class PolishOutcome:
    """One attempt: the lowest-cost point it flew, that cost, its flights, and whether
    that point met the goal."""

    position: Array
    value: float
    flights: int
    solved: bool


class _Attempt:
    """The flights of one attempt: the budget, the lowest cost seen and where."""

    def __init__(self, fly: Flyer, x0: Array, budget: int, goal: float) -> None:
        self.fly, self.budget, self.goal = fly, budget, goal
        self.flights, self.best, self.value, self.solved = 0, x0.copy(), np.inf, False

    def __call__(self, x: Array) -> Array:
        if self.flights + x.shape[0] > self.budget:
            raise _Stop
        residuals, costs = self.fly(x)
        self.flights += x.shape[0]
        k = int(np.argmin(costs))
        if costs[k] < self.value:
            self.best, self.value = x[k].copy(), float(costs[k])
        if costs[k] <= self.goal:
            self.solved = True
            raise _Stop
        return np.where(np.isfinite(residuals), residuals, FAILED_RESIDUAL)


def polish(fly: Flyer, x0: Array, lower: Array, upper: Array, settings: PolishSettings,
           goal: float = 0.0) -> PolishOutcome:  # fmt: skip
    """Target the touchdown from ``x0`` within ``[lower, upper]`` (see the module docstring).

    Stops at the first flight whose cost is at most ``goal``, after ``settings.flights``
    flights, or when the solver converges (a least-squares minimum that is not the goal:
    some condition cannot be met from here within the box). A start missing by more than
    ``settings.start_miss_m`` ends after its one flight.
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    x0 = np.clip(np.asarray(x0, dtype=float), lower, upper)
    span = upper - lower
    attempt = _Attempt(fly, x0, int(settings.flights), goal)
    cache: dict[bytes, Array] = {}

    def fun(x: Array) -> Array:
        r = attempt(x[None, :])[0]
        cache.clear()
        cache[x.tobytes()] = r
        return r

    def jac(x: Array) -> Array:
        base = cache.get(x.tobytes())
        h = settings.step_fraction * span
        h = np.where(x + h > upper, -h, h)  # step inward at the upper bound
        points = np.repeat(x[None, :], len(x) + int(base is None), axis=0)
        points[-len(x) :] += np.diag(h)
        r = attempt(points)
        if base is None:
            base, r = r[0], r[1:]
        return np.asarray((r - base).T / h, dtype=float)

    try:
        start = fun(x0)
        if float(np.linalg.norm(start[:3])) <= settings.start_miss_m:
            least_squares(fun, x0, jac=jac, bounds=(lower, upper), method="trf",
                          x_scale=span, max_nfev=int(settings.flights))  # fmt: skip
    except _Stop:
        pass
    return PolishOutcome(attempt.best, attempt.value, attempt.flights, attempt.solved)
