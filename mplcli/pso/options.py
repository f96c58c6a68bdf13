"""Options for one PSO run: a frozen, validated record with the seed toolbox's defaults.

The toolbox (``pso.m``) took its settings as a 13-element vector ``P`` plus positional
arguments; here each has a name. Mapping to the toolbox:

==========================  ======================  =======================
field                       toolbox                 default
==========================  ======================  =======================
``particles``               ``P(3)``                24
``max_epochs``              ``P(2)``                2000
``c1``, ``c2``              ``P(4)``, ``P(5)``      2, 2 (clerc: 2.05)
``inertia_start``           ``P(6)``                0.9
``inertia_end``             ``P(7)``                0.4
``inertia_end_epoch``       ``P(8)``                1500
``stall_tol``               ``P(9)``                1e-25
``stall_epochs``            ``P(10)``               250
``goal``                    ``P(11)`` (errgoal)     None (NaN)
``variant``                 ``P(12)``               ``"common"``
``max_velocity``            ``mv``                  4
``lower``, ``upper``        ``VarRange``            -100, 100
``mode``                    ``minmax`` 0/1/2        ``"min"``
``boundary``                ``posmaskmeth``         ``"bounce"`` (3)
``track``                   ``chkdyn``              True
==========================  ======================  =======================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError

Mode = Literal["min", "max", "target"]
MODES: tuple[str, ...] = ("min", "max", "target")
VARIANT_NAMES: tuple[str, ...] = ("common", "trelea1", "trelea2", "clerc", "hassan")
BOUNDARY_NAMES: tuple[str, ...] = ("none", "saturate", "wrap", "bounce")

#: A scalar (every dimension) or one value per dimension; stored as a float or a tuple.
Bound = float | Sequence[float] | NDArray[np.float64]


def _as_tuple(value: Bound, name: str) -> float | tuple[float, ...]:
    if np.ndim(value) == 0:
        return float(value)  # type: ignore[arg-type]
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or arr.size == 0:
        raise MplcliError(f"PSO option {name}: expected a number or a 1-D list, got {value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class PSOOptions:
    """Settings of one PSO run (the toolbox's defaults unless given).

    Parameters
    ----------
    dims
        Number of dimensions searched.
    particles
        Swarm size (at least 2).
    max_epochs
        Maximum number of epochs (iterations).
    variant
        Velocity rule: ``"common"`` (inertia weight, linearly decreasing), ``"trelea1"``
        (w 0.6, c 1.7), ``"trelea2"`` (w 0.729, c 1.494), ``"clerc"`` (constriction from
        ``c1 + c2`` and ``kappa``) or ``"hassan"`` (w 0.5, c 1.5). See
        :mod:`mplcli.pso.variants`.
    c1, c2
        Acceleration constants toward the personal and the global best, used by ``common``
        (default 2 and 2, the toolbox's) and ``clerc`` (default 2.05 and 2.05, which give
        the standard constriction 0.7298; the toolbox's 2 and 2 give ``chi = 1``, no
        damping at all). The other variants carry their own constants and ignore these.
    inertia_start, inertia_end, inertia_end_epoch
        Common variant: the inertia weight falls linearly from ``inertia_start`` at epoch 1 to
        ``inertia_end`` at ``inertia_end_epoch`` and stays there.
    kappa
        Clerc's constriction parameter (1 is standard).
    lower, upper
        Search range: scalars (every dimension) or one value per dimension.
    max_velocity
        Velocity limit: a scalar or one value per dimension.
    mode
        ``"min"``, ``"max"`` or ``"target"`` (minimize ``|f - goal|``; needs ``goal``).
    goal
        Error goal. ``min``: stop once the best value is ``<= goal``; ``max``: ``>= goal``;
        ``target``: the value sought, stop once ``|best - goal| <= goal_tol``.
    goal_tol
        Target mode only: how close to ``goal`` counts as reached (``>= 0``).
    stall_tol, stall_epochs
        Stagnation stop: stop after ``stall_epochs`` consecutive epochs in each of which the
        global best value changed by less than ``stall_tol``. ``stall_epochs=None`` disables.
    boundary
        What happens to a particle that leaves the range: ``"none"``, ``"saturate"``,
        ``"wrap"`` (to the opposite bound) or ``"bounce"`` (stop at the bound, reverse).
    track
        Dynamic-environment tracker (global best as sentry); see :mod:`mplcli.pso.core`.
    track_poll_epochs, track_threshold, track_agitation
        The tracker polls every ``track_poll_epochs`` epochs, fires when the sentry's value
        changed by at least ``track_threshold`` (relative), and multiplies velocities by
        ``track_agitation``.
    record_positions
        Keep every epoch's swarm positions in the result (memory: epochs x particles x dims).
    """

    dims: int
    particles: int = 24
    max_epochs: int = 2000
    variant: str = "common"
    c1: float | None = None
    c2: float | None = None
    inertia_start: float = 0.9
    inertia_end: float = 0.4
    inertia_end_epoch: int = 1500
    kappa: float = 1.0
    lower: Bound = -100.0
    upper: Bound = 100.0
    max_velocity: Bound = 4.0
    mode: str = "min"
    goal: float | None = None
    goal_tol: float = 0.0
    stall_tol: float = 1e-25
    stall_epochs: int | None = 250
    boundary: str = "bounce"
    track: bool = True
    track_poll_epochs: int = 5
    track_threshold: float = 0.05
    track_agitation: float = 10.0
    record_positions: bool = False

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "max_velocity"):
            object.__setattr__(self, name, _as_tuple(getattr(self, name), name))
        object.__setattr__(self, "variant", str(self.variant).lower())
        object.__setattr__(self, "boundary", str(self.boundary).lower())
        object.__setattr__(self, "mode", str(self.mode).lower())
        self._validate()

    def _validate(self) -> None:
        def need(ok: bool, message: str) -> None:
            if not ok:
                raise MplcliError(f"PSO option {message}")

        need(
            _is_int(self.dims) and self.dims >= 1, f"dims must be an integer >= 1, got {self.dims}"
        )
        need(
            _is_int(self.particles) and self.particles >= 2,
            f"particles must be an integer >= 2, got {self.particles}",
        )
        need(
            _is_int(self.max_epochs) and self.max_epochs >= 1,
            f"max_epochs must be an integer >= 1, got {self.max_epochs}",
        )
        need(
            self.variant in VARIANT_NAMES,
            f"variant: unknown {self.variant!r}; expected one of {', '.join(VARIANT_NAMES)}",
        )
        need(
            self.boundary in BOUNDARY_NAMES,
            f"boundary: unknown {self.boundary!r}; expected one of {', '.join(BOUNDARY_NAMES)}",
        )
        need(self.mode in MODES, f"mode: unknown {self.mode!r}; expected one of min, max, target")
        for name in ("c1", "c2", "inertia_start", "inertia_end", "kappa", "track_agitation"):
            value = getattr(self, name)
            if value is not None:
                need(math.isfinite(value) and value >= 0, f"{name} must be finite and >= 0")
        need(
            _is_int(self.inertia_end_epoch) and self.inertia_end_epoch >= 1,
            f"inertia_end_epoch must be an integer >= 1, got {self.inertia_end_epoch}",
        )
        lo, hi = self.bounds()
        need(bool(np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))), "range must be finite")
        bad = np.flatnonzero(lo >= hi)
        need(
            bad.size == 0,
            "range: lower bound must be below upper bound"
            + (f" (dimension {bad[0] + 1}: {lo[bad[0]]:g} >= {hi[bad[0]]:g})" if bad.size else ""),
        )
        vmax = self.velocity_limit()
        need(
            bool(np.all(np.isfinite(vmax)) and np.all(vmax > 0)), "max_velocity must be finite, > 0"
        )
        if self.mode == "target":
            need(self.goal is not None, "mode 'target' needs a goal (the value to reach)")
        if self.goal is not None:
            need(math.isfinite(self.goal), f"goal must be finite, got {self.goal}")
        need(
            math.isfinite(self.goal_tol) and self.goal_tol >= 0,
            f"goal_tol must be >= 0, got {self.goal_tol}",
        )
        need(math.isfinite(self.stall_tol) and self.stall_tol >= 0, "stall_tol must be >= 0")
        need(
            self.stall_epochs is None or (_is_int(self.stall_epochs) and self.stall_epochs >= 1),
            f"stall_epochs must be None or an integer >= 1, got {self.stall_epochs}",
        )
        need(
            _is_int(self.track_poll_epochs) and self.track_poll_epochs >= 1,
            "track_poll_epochs must be an integer >= 1",
        )
        need(
            math.isfinite(self.track_threshold) and self.track_threshold > 0,
            "track_threshold must be > 0",
        )

    def _per_dim(self, value: Bound, name: str) -> NDArray[np.float64]:
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            return np.full(self.dims, float(arr))
        if arr.size != self.dims:
            raise MplcliError(
                f"PSO option {name}: has {arr.size} values but dims is {self.dims}"
                " (give one number, or one per dimension)"
            )
        return arr.copy()

    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Return the lower and upper bounds as arrays of shape ``(dims,)``."""
        return self._per_dim(self.lower, "lower"), self._per_dim(self.upper, "upper")

    def velocity_limit(self) -> NDArray[np.float64]:
        """Return the maximum velocity as an array of shape ``(dims,)``."""
        return self._per_dim(self.max_velocity, "max_velocity")

    def evaluations(self, epochs: int) -> int:
        """Cost evaluations used by a run of ``epochs`` epochs.

        The initial swarm, then per epoch the swarm plus (when tracking) the sentry: with the
        defaults ``24 + 25 * epochs``, as in the toolbox.
        """
        return self.particles + (self.particles + int(self.track)) * epochs


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)
