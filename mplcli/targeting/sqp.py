"""``srchm = 5``: sequential quadratic programming, by scipy's SLSQP (POST offers NPSOL).

SLSQP works in the scaled variables of :mod:`.problem` with the same finite-difference
gradients as the projected gradient method: whenever it asks for derivatives at a point,
the point's ``n`` perturbed trajectories are flown as one batch. A trajectory that fails
inside SLSQP's line search ends the search (``trajectory failed``) at the last iterate.
An optimization that ends outside the end conditions answers, like the projected
gradient, with the best iterate (the lowest cost) that was within them, if any was.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import Bounds, minimize

from mplcli.targeting.evaluate import Evaluation, Gradient, finite_differences
from mplcli.targeting.pga import blocked, direction
from mplcli.targeting.problem import Scaled
from mplcli.targeting.result import (
    CONVERGED,
    INFEASIBLE,
    ITERATION_LIMIT,
    STALLED,
    TRAJECTORY_FAILED,
    SearchResult,
)
from mplcli.targeting.tracker import Tracker

#: SLSQP exit codes -> outcome (others: stalled).
_OUTCOMES = {0: CONVERGED, 9: ITERATION_LIMIT, 3: INFEASIBLE, 4: INFEASIBLE, 5: INFEASIBLE,
             6: INFEASIBLE, 8: STALLED}  # fmt: skip


class _Done(Exception):
    """Targeting only: the end conditions hold, so the search is over (as in POST)."""


class _Failed(Exception):
    def __init__(self, why: str) -> None:
        super().__init__(why)
        self.why = why


def sequential_quadratic(tracker: Tracker) -> SearchResult:
    """Run SLSQP from the spec's first guesses."""
    flyer, spec = tracker.flyer, tracker.spec
    x0 = tracker.x.copy()
    first = tracker.first_differences()
    if isinstance(first, SearchResult):
        return first
    s = Scaled.of(spec, first.center)
    tracker.record(x0, first.center, 0.0)
    if spec.cost is None and s.feasible(s.c(first.center)[0]):
        return tracker.result(CONVERGED, "every end condition holds within its tolerance")
    points: dict[bytes, Evaluation] = {s.z(x0).tobytes(): first.center}
    grads: dict[bytes, Gradient] = {s.z(x0).tobytes(): first}
    lo, hi = s.bounds

    def point(z: np.ndarray) -> Evaluation:
        key = np.asarray(z, dtype=float).tobytes()
        if key not in points:
            ev = flyer.fly(s.x(z)[None, :])
            if not ev.ok[0]:
                raise _Failed(ev.failure[0])
            points[key] = ev
        return points[key]

    def gradient(z: np.ndarray) -> Gradient:
        key = np.asarray(z, dtype=float).tobytes()
        if key not in grads:
            g = finite_differences(flyer, s.x(z), center=point(z))
            if g is None:
                raise _Failed("a perturbed trajectory fails both ways")
            grads[key] = g
        return grads[key]

    eq, ineq = np.flatnonzero(s.equality), np.flatnonzero(~s.equality)
    constraints = []
    if len(eq):
        constraints.append({"type": "eq", "fun": lambda z: s.c(point(z))[0][eq],
                            "jac": lambda z: s.gradients(gradient(z))[1][eq]})  # fmt: skip
    if len(ineq):
        constraints.append({"type": "ineq", "fun": lambda z: -s.c(point(z))[0][ineq],
                            "jac": lambda z: -s.gradients(gradient(z))[1][ineq]})  # fmt: skip
    last = [s.z(x0)]
    # the best iterate within the end conditions: (scaled cost, z)
    kept: list[tuple[float, np.ndarray]] = []
    if s.feasible(s.c(first.center)[0]):
        kept.append((float(s.f(first.center)[0]), s.z(x0)))

    def callback(zk: np.ndarray) -> None:
        z = np.clip(np.asarray(zk, dtype=float), lo, hi)
        step = float(np.abs(z - last[0]).max())
        last[0] = z.copy()
        tracker.record(s.x(z), point(z), step)
        feasible = s.feasible(s.c(point(z))[0])
        if spec.cost is None and feasible:
            raise _Done
        f = float(s.f(point(z))[0])
        if feasible and (not kept or f < kept[0][0]):
            kept[:] = [(f, z.copy())]

    try:
        res = minimize(
            lambda z: float(s.f(point(z))[0]),
            s.z(x0),
            jac=lambda z: s.gradients(gradient(z))[0],
            method="SLSQP",
            bounds=Bounds(lo, hi),
            constraints=constraints,
            callback=callback,
            options={"maxiter": spec.max_iterations, "ftol": spec.cost_tolerance * 1e-2},
        )
    except _Done:
        return tracker.result(CONVERGED, "every end condition holds within its tolerance")
    except _Failed as failed:
        return tracker.result(TRAJECTORY_FAILED, f"a trajectory failed during the search "
                              f"({failed.why}); stopped at the last iterate")  # fmt: skip
    z = np.clip(np.asarray(res.x, dtype=float), lo, hi)
    if not np.array_equal(z, last[0]):
        try:
            tracker.record(s.x(z), point(z), float(np.abs(z - last[0]).max()))
        except _Failed as failed:
            return tracker.result(TRAJECTORY_FAILED, f"SLSQP's answer does not fly "
                                  f"({failed.why})")  # fmt: skip
    feasible = s.feasible(s.c(point(z))[0])
    outcome = _OUTCOMES.get(int(res.status), STALLED)
    if outcome == CONVERGED and not feasible:
        outcome = INFEASIBLE
    if spec.cost is None and feasible:
        return tracker.result(CONVERGED, "every end condition holds within its tolerance")
    if outcome == STALLED and not feasible:
        try:
            c = s.c(point(z))[0]
            df, dc = s.gradients(gradient(z))
        except _Failed:
            pass
        else:
            d = direction(z, c, df, dc, s, 0.0)
            if blocked(z, c, dc, d.dz_r, d.active, s):
                outcome = INFEASIBLE
    message = f"SLSQP: {res.message}"
    if outcome != CONVERGED and tracker.worst():
        message += f"; {tracker.worst()}"
    if outcome != CONVERGED and not feasible and kept:
        z_best = kept[0][1]
        tracker.record(s.x(z_best), point(z_best), float(np.abs(z_best - z).max()))
        message += "; the answer is the best iterate within the end conditions"
    return tracker.result(outcome, message)
