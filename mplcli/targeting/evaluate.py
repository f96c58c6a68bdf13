"""Flying search points: many values of the independent variables as one engine batch.

A *point* is one value of every independent variable (deck units). :class:`Flyer` turns
points into rows of the program's values matrix and flies them with one kernel call
(:func:`mplcli.engine.run_kernel`), then reads the cost and the dependent variables from
the rows the engine records when each event fires. :func:`finite_differences` flies a point
and its perturbed copies together: the gradients of one iteration are one batch.

``wprop`` read at an event after the engine ran dry is the propellant it lacked, as a
negative number: the weight flow of a thrust equal to the weight there (``weight /
ispv(1)``) times the seconds between the cut-off and the event. Where the engine did not
run dry it is the engine's ``wprop``. The engine's own value stays 0 once it is dry, so a
search holding propellant at touchdown would see no derivative to restore it by; the
deficit continues it through 0 (a burn a little too long lacks a little propellant).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mplcli.engine import FlightProgram, run_kernel
from mplcli.engine import layout as L
from mplcli.engine.integrator import MISC_NAMES
from mplcli.engine.result import target_offsets
from mplcli.errors import MplcliError
from mplcli.targeting.spec import SearchSpec

#: Derived outputs a search may use besides the engine's outputs.
DERIVED = ("dprng1",)


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Flown points; row ``k`` of every array belongs to point ``k``.

    ``cost`` is NaN without a cost; ``values`` holds the dependent variables ``(k, m)``;
    ``failure`` is ``""`` for a usable trajectory, else why it is not.
    """

    points: np.ndarray
    ok: np.ndarray
    cost: np.ndarray
    values: np.ndarray
    failure: tuple[str, ...]

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def row(self, k: int) -> Evaluation:
        return _take(self, [k])


def _take(ev: Evaluation, rows: list[int]) -> Evaluation:
    return Evaluation(ev.points[rows], ev.ok[rows], ev.cost[rows], ev.values[rows],
                      tuple(ev.failure[r] for r in rows))  # fmt: skip


def concatenate(parts: list[Evaluation]) -> Evaluation:
    """The rows of ``parts``, in order."""
    return Evaluation(
        np.concatenate([p.points for p in parts]),
        np.concatenate([p.ok for p in parts]),
        np.concatenate([p.cost for p in parts]),
        np.concatenate([p.values for p in parts]),
        tuple(f for p in parts for f in p.failure),
    )


class Flyer:
    """Flies points of ``spec``'s independent variables through ``program``.

    Counts the trajectories (``flights``) and kernel calls (``batches``) it makes.
    """

    def __init__(self, program: FlightProgram, spec: SearchSpec) -> None:
        self.program = program
        self.spec = spec
        self.columns = [program.column_of(u.key) for u in spec.independents]
        numbers = [e.number for e in program.events]
        self._reads: list[tuple[int, str]] = []
        wanted = [(c.event, c.name) for c in spec.conditions]
        if spec.cost is not None:
            wanted.append((spec.cost.event, spec.cost.name))
        for number, name in wanted:
            if number not in numbers:
                raise MplcliError(f"{program.deck_path}: the search names event {number:g}, "
                                  "which is not in the deck")  # fmt: skip
            name = L.OUTPUT_ALIASES.get(name, name)
            if name not in L.OUTPUT_NAMES and name not in DERIVED:
                raise MplcliError(f"{program.deck_path}: {name!r} is not an output variable")
            self._reads.append((numbers.index(number), name))
        self.flights = 0
        self.batches = 0
        try:
            self._isp = program.column_of((program.events[0].number, "ispv", 1))
        except MplcliError:
            self._isp = -1

    def _deficit(self, rows: np.ndarray, misc: np.ndarray, values: np.ndarray) -> np.ndarray:
        """The propellant (N) the engine lacked at each row's time (0 where it did not run
        dry before it): see the module docstring."""
        if self._isp < 0:
            return np.zeros(len(rows))
        cut = misc[:, MISC_NAMES.index("cutoff_time")]
        late = np.nan_to_num(rows[:, L.OUTPUT_NAMES.index("time")] - cut, nan=0.0)
        flow = rows[:, L.OUTPUT_NAMES.index("weight")] / values[:, self._isp]
        return np.where(late > 0.0, flow * late, 0.0)

    def values(self, points: np.ndarray) -> np.ndarray:
        """The values matrix that flies ``points`` (shape ``(k, n)``)."""
        values = np.tile(self.program.values, (len(points), 1))
        values[:, self.columns] = points
        return values

    def fly(self, points: np.ndarray) -> Evaluation:
        """Fly ``points`` (shape ``(k, n)``) as one batch."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        result = run_kernel(self.program, self.values(points), record=False)
        self.flights += len(points)
        self.batches += 1
        k = len(points)
        read = np.full((k, len(self._reads)), np.nan)
        ok = result.ok.copy()
        failure = ["" if o else f"trajectory {result.status_names[i]}" for i, o in enumerate(ok)]
        starts = result.offsets[:-1]
        for j, (e, name) in enumerate(self._reads):
            fired = result.event_state[:, e] == L.EV_FIRED
            rows = result.records[starts + np.maximum(result.event_row[:, e], 0)]
            if name == "dprng1":
                column = target_offsets(rows, result.misc)["horizontal"]
            else:
                column = rows[:, L.OUTPUT_NAMES.index(name)]
            if name == "wprop":
                column = column - self._deficit(rows, result.misc, result.values)
            read[:, j] = np.where(fired, column, np.nan)
            for i in np.flatnonzero(~fired & ok):
                label = self.program.events[e].label
                failure[i] = f"event {label} did not fire"
        finite = np.isfinite(read).all(axis=1)
        for i in np.flatnonzero(ok & ~finite):
            failure[i] = failure[i] or "a dependent variable is not finite"
        ok &= finite
        m = len(self.spec.conditions)
        cost = read[:, m] if self.spec.cost is not None else np.full(k, np.nan)
        return Evaluation(points, ok, cost, read[:, :m], tuple(failure))


@dataclass(frozen=True, eq=False)
class Gradient:
    """The finite-difference derivatives at one point.

    ``cost_gradient`` is d cost / d u ``(n,)`` (zeros without a cost), ``jacobian`` the
    dependent variables' d value / d u ``(m, n)``; ``steps`` the signed perturbations used.
    ``perturbed`` holds the perturbed flights (row ``i`` perturbs variable ``i``).
    """

    center: Evaluation
    cost_gradient: np.ndarray
    jacobian: np.ndarray
    steps: np.ndarray
    perturbed: Evaluation


def finite_differences(
    flyer: Flyer, x: np.ndarray, center: Evaluation | None = None, one_at_a_time: bool = False
) -> Gradient | None:
    """Forward differences at ``x``: the point and its ``n`` perturbed copies in one batch.

    A perturbation that would cross a bound, or whose trajectory fails, is taken backward
    instead (a second batch). ``center`` skips re-flying ``x``. ``one_at_a_time`` flies
    every trajectory alone (to check the batch). ``None`` when ``x`` itself fails or a
    variable fails both ways.
    """
    spec = flyer.spec
    x = np.asarray(x, dtype=float)
    n = len(x)
    h = np.array([u.step for u in spec.independents])
    upper = np.array([u.upper for u in spec.independents])
    sign = np.where(x + h > upper, -1.0, 1.0)
    steps = sign * h
    points = x + np.diag(steps)
    if center is None:
        points = np.vstack([x, points])

    def fly(p: np.ndarray) -> Evaluation:
        if not one_at_a_time:
            return flyer.fly(p)
        return concatenate([flyer.fly(p[k : k + 1]) for k in range(len(p))])

    flown = fly(points)
    if center is None:
        center, perturbed = flown.row(0), _take(flown, list(range(1, n + 1)))
    else:
        perturbed = flown
    if not center.ok[0]:
        return None
    bad = [i for i in range(n) if not perturbed.ok[i]]
    if bad:
        lower = np.array([u.lower for u in spec.independents])
        retry = []
        for i in bad:
            steps[i] = -steps[i]
            if not lower[i] <= x[i] + steps[i] <= upper[i]:
                return None
            retry.append(x + steps[i] * np.eye(n)[i])
        again = fly(np.array(retry))
        if not again.ok.all():
            return None
        rows = {i: k for k, i in enumerate(bad)}
        parts = [again.row(rows[i]) if i in rows else perturbed.row(i) for i in range(n)]
        perturbed = concatenate(parts)
    cost_gradient = (
        (perturbed.cost - center.cost[0]) / steps if spec.cost is not None else np.zeros(n)
    )
    jacobian = ((perturbed.values - center.values[0]) / steps[:, None]).T
    return Gradient(center, cost_gradient, jacobian.reshape(len(spec.conditions), n), steps,
                    perturbed)  # fmt: skip
