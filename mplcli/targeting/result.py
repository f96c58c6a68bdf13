"""What a search returns: its iterations and its answer, as frozen data."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from mplcli.targeting.spec import Key, SearchSpec

CONVERGED = "converged"
ITERATION_LIMIT = "iteration limit"
INFEASIBLE = "infeasible"
STALLED = "stalled"
TRAJECTORY_FAILED = "trajectory failed"
#: Every outcome of a search, converged first.
OUTCOMES = (CONVERGED, ITERATION_LIMIT, INFEASIBLE, STALLED, TRAJECTORY_FAILED)


@dataclass(frozen=True)
class Iteration:
    """One row of the iteration table.

    ``errors`` holds each end condition's error (:meth:`~.spec.Condition.error`, in its
    variable's unit); ``step`` the largest change of any independent variable in this
    iteration, relative to its scale (0 for the first guess; see
    :attr:`~.spec.Independent.scale`); ``flights`` the
    trajectories flown so far.
    """

    number: int
    cost: float | None
    errors: tuple[float, ...]
    step: float
    flights: int


@dataclass(frozen=True)
class SearchResult:
    """The outcome of :func:`~mplcli.targeting.search`.

    ``outcome`` is one of :data:`OUTCOMES`; ``message`` says why in one line. ``solution``
    maps each independent variable's key to its final value (the best point found, also
    when not converged); ``cost`` and ``errors`` are taken there. ``stalled`` marks an
    optimization that converged by POST's test only because no step improved its cost
    any more (the cost changed by nothing in the last iterations), not because the cost
    settled or its gradient balanced the end conditions: a point worth polishing.
    """

    spec: SearchSpec
    converged: bool
    outcome: str
    message: str
    solution: Mapping[Key, float]
    cost: float | None
    errors: tuple[float, ...]
    iterations: tuple[Iteration, ...]
    flights: int
    batches: int
    stalled: bool = False

    @property
    def values(self) -> tuple[float, ...]:
        """The solution in the order of ``spec.independents``."""
        return tuple(self.solution[u.key] for u in self.spec.independents)

    def within_tolerance(self) -> tuple[bool, ...]:
        """Per end condition: does it hold within its tolerance at the solution?"""
        return tuple(
            abs(e) <= c.tolerance for e, c in zip(self.errors, self.spec.conditions, strict=True)
        )
