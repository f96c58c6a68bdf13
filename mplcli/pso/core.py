"""The particle swarm optimizer: one loop for every variant, mode and boundary method.

Algorithm (one run)
-------------------
Initialization (epoch 0): positions are uniform random, and each dimension's column is
stretched so that its smallest value sits on the lower bound and its largest on the upper
bound (as the toolbox does); velocities are drawn the same way over ``[-vmax, vmax]``.
Seed positions, if given, then replace the first rows. The swarm is evaluated; personal
bests are the initial positions, the global best is the best of them.

Each epoch ``k = 1, 2, ...``:

1. velocity update ``v = chi (w(k) v + c1 r1 (pbest - x) + c2 r2 (gbest - x))`` with fresh
   uniform ``r1, r2`` (per particle and dimension; :mod:`mplcli.pso.variants`), then each
   component is clipped to ``[-vmax, vmax]``;
2. move ``x = x + v`` and apply the boundary method (:mod:`mplcli.pso.boundary`);
3. evaluate the swarm, and (tracker on) the global best position, the *sentry*, in the
   same cost call: ``cost`` receives ``particles + 1`` rows, the last one the sentry;
4. tracker (every ``track_poll_epochs`` epochs): if the global best has not moved since the
   previous epoch and the sentry's new value differs from the stored best value by at least
   ``track_threshold`` (relative; any change if the stored value is 0), the environment has
   changed: every personal best becomes the current position (with its new value), all
   velocities are multiplied by ``track_agitation``, and the global best keeps its position
   but takes the sentry's new value (so it competes fairly with the fresh personal bests);
5. personal bests improve where the new value is at least as good (ties move the personal
   best, as in the toolbox); the global best becomes the best personal best if it is at
   least as good;
6. stop checks, in this order: error goal, stagnation, callback, epoch limit.

Evaluations: ``particles`` for the initial swarm plus ``particles + 1`` per epoch with the
tracker on (``24 + 25 * epochs`` with the defaults, the toolbox's count), ``particles`` per
epoch with it off. Unlike the toolbox, every evaluation in an epoch is of a position not
evaluated before (the toolbox re-evaluated the initial swarm in its first epoch and never
evaluated its last move).

Modes: internally every mode minimizes a *fitness*: ``f`` (``min``), ``-f`` (``max``) or
``|f - goal|`` (``target``). Personal bests, the global best, the stagnation test and the
goal test in target mode all use that fitness, so target mode is consistent throughout.
NaN costs count as the worst possible fitness. The reported values (``best_value``,
``history``) are always the cost's own values.

Random numbers (for reproducing or injecting them): one ``numpy.random.Generator`` draws,
in this order, ``random((particles, dims))`` for the initial positions,
``random((particles, dims))`` for the initial velocities, then each epoch
``random((2, particles, dims))``, whose ``[0]`` is ``r1`` and ``[1]`` is ``r2``. Nothing else
draws, so the same seed gives the same run, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mplcli.errors import MplcliError
from mplcli.pso.boundary import get_boundary
from mplcli.pso.options import PSOOptions
from mplcli.pso.result import EpochProgress, PSOResult
from mplcli.pso.variants import coefficients

Array = NDArray[np.float64]
Cost = Callable[[Array], ArrayLike]
Callback = Callable[[EpochProgress], bool | None]
RandomSource = np.random.Generator | np.random.SeedSequence | int


@runtime_checkable
class EpochAware(Protocol):
    """A cost that changes with the epoch (a dynamic test function).

    :func:`optimize` calls ``set_epoch(k)`` before evaluating epoch ``k`` (0 for the
    initial swarm), so moving functions follow the epoch count, not the wall clock.
    """

    def set_epoch(self, epoch: int) -> None:
        """Make the cost that of epoch ``epoch``."""


def stretch_columns(u: Array, lower: Array, upper: Array) -> Array:
    """Map each column of ``u`` linearly so its minimum is ``lower`` and maximum ``upper``.

    A column whose values are all equal is mapped as if drawn on ``[0, 1]``.
    """
    lo_u = u.min(axis=0)
    span = u.max(axis=0) - lo_u
    flat = span <= 0.0
    unit = np.where(flat, u, (u - lo_u) / np.where(flat, 1.0, span))
    return lower + unit * (upper - lower)


def initial_swarm(
    rng: np.random.Generator, particles: int, lower: Array, upper: Array, vmax: Array
) -> tuple[Array, Array]:
    """Draw the initial positions and velocities (two ``(particles, dims)`` draws)."""
    dims = lower.shape[0]
    pos = stretch_columns(rng.random((particles, dims)), lower, upper)
    vel = stretch_columns(rng.random((particles, dims)), -vmax, vmax)
    return pos, vel


def velocity_update(
    vel: Array,
    pos: Array,
    pbest: Array,
    gbest: Array,
    r1: Array,
    r2: Array,
    coeffs: tuple[float, float, float, float],
    scratch: Array | None = None,
) -> Array:
    """Apply ``v = chi (w v + c1 r1 (pbest - x) + c2 r2 (gbest - x))`` to ``vel`` in place.

    Parameters
    ----------
    vel, pos, pbest, r1, r2
        Arrays of shape ``(particles, dims)``; ``vel`` is overwritten.
    gbest
        Global best position, shape ``(dims,)``.
    coeffs
        ``(chi, w, c1, c2)``, e.g. from :meth:`mplcli.pso.variants.Coefficients.at`.
    scratch
        Optional work array shaped like ``vel`` (saves an allocation per call).

    Returns
    -------
    numpy.ndarray
        ``vel``.
    """
    chi, w, c1, c2 = coeffs
    s = np.empty_like(vel) if scratch is None else scratch
    vel *= w
    np.subtract(pbest, pos, out=s)
    s *= r1
    s *= c1
    vel += s
    np.subtract(gbest, pos, out=s)
    s *= r2
    s *= c2
    vel += s
    if chi != 1.0:
        vel *= chi
    return vel


def as_generator(rng: RandomSource) -> np.random.Generator:
    """Return ``rng`` if it is a Generator, else a new one seeded with it."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, bool) or not isinstance(rng, int | np.integer | np.random.SeedSequence):
        raise MplcliError(f"PSO seed must be an int, SeedSequence or Generator, got {rng!r}")
    if isinstance(rng, int | np.integer) and rng < 0:
        raise MplcliError(f"PSO seed must be a non-negative integer, got {rng}")
    return np.random.default_rng(rng)


def _check_seed_positions(
    seed_positions: ArrayLike, options: PSOOptions, lower: Array, upper: Array
) -> Array:
    seeds = np.array(seed_positions, dtype=float, ndmin=2)
    if seeds.ndim != 2 or seeds.shape[1] != options.dims:
        raise MplcliError(
            f"seed positions have shape {np.shape(seed_positions)}; expected (n, {options.dims})"
            f" with n <= {options.particles} (one row per seeded particle, one column per"
            " dimension)"
        )
    if seeds.shape[0] > options.particles:
        raise MplcliError(
            f"{seeds.shape[0]} seed positions given but the swarm has only"
            f" {options.particles} particles"
        )
    if not np.all(np.isfinite(seeds)):
        raise MplcliError("seed positions must be finite")
    if options.boundary != "none" and (np.any(seeds < lower) or np.any(seeds > upper)):
        raise MplcliError("seed positions must lie inside the search range")
    return seeds


def optimize(
    cost: Cost,
    options: PSOOptions,
    rng: RandomSource,
    seed_positions: ArrayLike | None = None,
    callback: Callback | None = None,
) -> PSOResult:
    """Run particle swarm optimization on a vectorized cost (see the module docstring).

    Parameters
    ----------
    cost
        ``cost(X)`` with ``X`` of shape ``(m, dims)`` returns ``m`` values, one per row.
        ``m`` is ``options.particles``, plus one (the sentry, last row) per epoch when the
        tracker is on. ``X`` is read-only. A cost with a ``set_epoch`` method
        (:class:`EpochAware`) is told the epoch before each evaluation.
    options
        The run's settings.
    rng
        A ``numpy.random.Generator``, or a seed (int or SeedSequence) for a new one.
    seed_positions
        Optional ``(n, dims)`` positions for the first ``n`` particles (``n <= particles``).
    callback
        Called after every epoch (the last one too) with an :class:`EpochProgress`;
        returning True stops the run (stop reason ``"callback"``) unless it stopped already.

    Returns
    -------
    PSOResult
        Best position and value, epochs, evaluations, stop reason and history.
    """
    gen = as_generator(rng)
    n, d = options.particles, options.dims
    lower, upper = options.bounds()
    vmax = options.velocity_limit()
    neg_vmax = -vmax
    handler = get_boundary(options.boundary)
    coeffs = coefficients(options)
    track = bool(options.track)
    m = n + int(track)
    mode, goal = options.mode, options.goal
    target = 0.0 if goal is None else goal
    goal_tol = options.goal_tol
    stall_tol, stall_epochs = options.stall_tol, options.stall_epochs
    poll, threshold = options.track_poll_epochs, options.track_threshold
    max_epochs = options.max_epochs

    x_all = np.empty((m, d))
    pos = x_all[:n]
    pos[...], vel = initial_swarm(gen, n, lower, upper, vmax)
    if seed_positions is not None:
        seeds = _check_seed_positions(seed_positions, options, lower, upper)
        pos[: seeds.shape[0]] = seeds
    x_view = x_all.view()
    x_view.flags.writeable = False
    set_epoch = cost.set_epoch if isinstance(cost, EpochAware) else None

    def evaluate(rows: int) -> Array:
        out = np.asarray(cost(x_view[:rows]), dtype=float)
        if out.shape != (rows,):
            if out.size != rows:
                raise MplcliError(
                    f"the cost returned shape {out.shape} for {rows} particles;"
                    f" expected ({rows},): one value per row of X"
                )
            out = out.reshape(rows)
        return out

    nan_mask = np.empty(n, dtype=bool)

    def fitness(raw: Array, out: Array) -> Array:
        if mode == "min":
            np.copyto(out, raw)
        elif mode == "max":
            np.negative(raw, out=out)
        else:
            np.subtract(raw, target, out=out)
            np.abs(out, out=out)
        mask = np.isnan(out, out=nan_mask[: out.shape[0]])
        if mask.any():
            out[mask] = np.inf
        return out

    def scalar_fitness(value: float) -> float:
        return float(fitness(np.array([value]), np.empty(1))[0])

    def goal_reached(raw: float, fit: float) -> bool:
        if goal is None:
            return False
        if mode == "min":
            return raw <= goal
        if mode == "max":
            return raw >= goal
        return fit <= goal_tol

    # epoch 0: the initial swarm
    if set_epoch is not None:
        set_epoch(0)
    raw = evaluate(n)
    pbest = pos.copy()
    pbest_raw = raw.copy()
    pbest_fit = fitness(raw, np.empty(n))
    i = int(np.argmin(pbest_fit))
    gbest = pbest[i].copy()
    gbest_raw, gbest_fit = float(pbest_raw[i]), float(pbest_fit[i])

    history = np.empty(max_epochs + 1)
    best_history = np.empty((max_epochs + 1, d))
    positions = np.empty((max_epochs + 1, n, d)) if options.record_positions else None
    history[0] = gbest_raw
    best_history[0] = gbest
    if positions is not None:
        positions[0] = pos

    rand = np.empty((2, n, d))
    scratch = np.empty((n, d))
    fit = np.empty(n)
    better = np.empty(n, dtype=bool)
    sentry = gbest.copy()
    resets: list[int] = []
    stall = 0
    epoch = 0
    stop_reason = "goal" if goal_reached(gbest_raw, gbest_fit) else "max_epochs"

    while stop_reason == "max_epochs" and epoch < max_epochs:
        epoch += 1
        gen.random(out=rand)
        velocity_update(vel, pos, pbest, gbest, rand[0], rand[1], coeffs.at(epoch), scratch)
        np.minimum(vel, vmax, out=vel)
        np.maximum(vel, neg_vmax, out=vel)
        pos += vel
        handler(pos, vel, lower, upper)
        if track:
            x_all[n] = gbest
        if set_epoch is not None:
            set_epoch(epoch)
        raw = evaluate(m)
        swarm_raw = raw[:n]
        fitness(swarm_raw, fit)

        reset = False
        if track:
            sentry_raw = float(raw[n])
            if epoch % poll == 0 and np.array_equal(sentry, gbest):
                change = abs(sentry_raw - gbest_raw)
                reset = change != 0.0 and change >= threshold * abs(gbest_raw)
            if reset:
                pbest[...] = pos
                pbest_fit[...] = fit
                pbest_raw[...] = swarm_raw
                vel *= options.track_agitation
                gbest_raw, gbest_fit = sentry_raw, scalar_fitness(sentry_raw)
                resets.append(epoch)
            sentry[...] = gbest
        if not reset:
            np.less_equal(fit, pbest_fit, out=better)
            np.copyto(pbest, pos, where=better[:, None])
            np.copyto(pbest_fit, fit, where=better)
            np.copyto(pbest_raw, swarm_raw, where=better)

        previous_fit = gbest_fit
        i = int(np.argmin(pbest_fit))
        if pbest_fit[i] <= gbest_fit:
            gbest[...] = pbest[i]
            gbest_raw, gbest_fit = float(pbest_raw[i]), float(pbest_fit[i])
        history[epoch] = gbest_raw
        best_history[epoch] = gbest
        if positions is not None:
            positions[epoch] = pos

        if goal_reached(gbest_raw, gbest_fit):
            stop_reason = "goal"
        elif stall_epochs is not None:
            same = gbest_fit == previous_fit
            stall = stall + 1 if same or abs(gbest_fit - previous_fit) < stall_tol else 0
            if stall >= stall_epochs:
                stop_reason = "stagnation"
        if callback is not None:
            progress = EpochProgress(epoch, max_epochs, gbest_raw, gbest.copy(), reset)
            if callback(progress) and stop_reason == "max_epochs":
                stop_reason = "callback"

    return PSOResult(
        best_position=gbest.copy(),
        best_value=gbest_raw,
        epochs=epoch,
        evaluations=options.evaluations(epoch),
        stop_reason=stop_reason,
        history=history[: epoch + 1].copy(),
        best_position_history=best_history[: epoch + 1].copy(),
        final_positions=pos.copy(),
        positions=None if positions is None else positions[: epoch + 1].copy(),
        tracker_resets=tuple(resets),
        options=options,
    )
