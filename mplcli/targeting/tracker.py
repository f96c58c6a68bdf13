"""Bookkeeping shared by the search methods: the iteration table and the final answer."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mplcli.targeting.evaluate import Evaluation, Flyer, Gradient, finite_differences
from mplcli.targeting.result import CONVERGED, TRAJECTORY_FAILED, Iteration, SearchResult
from mplcli.targeting.spec import SearchSpec

OnIteration = Callable[[Iteration], None]


class Tracker:
    """Records iterations (calling ``on_iteration`` with each) and builds the result."""

    def __init__(self, flyer: Flyer, on_iteration: OnIteration | None = None) -> None:
        self.flyer = flyer
        self.spec: SearchSpec = flyer.spec
        self.on_iteration = on_iteration
        self.iterations: list[Iteration] = []
        self.x: np.ndarray = np.array([u.guess for u in self.spec.independents], dtype=float)
        self.at: Evaluation | None = None

    def record(self, x: np.ndarray, ev: Evaluation, step: float) -> Iteration:
        """Make ``x`` (flown as ``ev``) the current point and add its table row."""
        self.x, self.at = np.asarray(x, dtype=float).copy(), ev
        errors = tuple(
            c.error(float(v)) for c, v in zip(self.spec.conditions, ev.values[0], strict=True)
        )
        cost = float(ev.cost[0]) if self.spec.cost is not None else None
        row = Iteration(len(self.iterations), cost, errors, float(step), self.flyer.flights)
        self.iterations.append(row)
        if self.on_iteration is not None:
            self.on_iteration(row)
        return row

    def first_differences(self) -> Gradient | SearchResult:
        """The finite differences at the first guess; when they cannot be flown, the first
        guess is recorded and the failed result returned."""
        x = self.x.copy()
        grad = finite_differences(self.flyer, x)
        if grad is not None:
            return grad
        first = self.flyer.fly(x[None, :])
        self.record(x, first, 0.0)
        if not first.ok[0]:
            why = "the first guess does not fly: " + first.failure[0]
        else:
            why = "a perturbed trajectory of the first guess fails both ways"
        return self.result(TRAJECTORY_FAILED, why)

    def result(self, outcome: str, message: str, stalled: bool = False) -> SearchResult:
        """The search's answer at the current point (``stalled``: see
        :class:`~.result.SearchResult`)."""
        last = self.iterations[-1] if self.iterations else None
        return SearchResult(
            spec=self.spec,
            converged=outcome == CONVERGED,
            outcome=outcome,
            message=message,
            solution={
                u.key: float(v) for u, v in zip(self.spec.independents, self.x, strict=True)
            },  # fmt: skip
            cost=last.cost if last else None,
            errors=last.errors if last else (),
            iterations=tuple(self.iterations),
            flights=self.flyer.flights,
            batches=self.flyer.batches,
            stalled=stalled and outcome == CONVERGED,
        )

    def worst(self) -> str:
        """The condition furthest outside its tolerance, as text (``""`` if all hold)."""
        if not self.iterations:
            return ""
        ratios = [
            (abs(e) / c.tolerance, c, e)
            for c, e in zip(self.spec.conditions, self.iterations[-1].errors, strict=True)
        ]
        bad = [r for r in ratios if r[0] > 1.0]
        if not bad:
            return ""
        _, c, e = max(bad, key=lambda r: r[0])
        return f"{c.label} is off by {e:+.4g} (tolerance {c.tolerance:g})"
