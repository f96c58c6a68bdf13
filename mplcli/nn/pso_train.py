"""Particle-swarm training (the seed toolbox's ``trainpso``) through :mod:`mplcli.pso`.

Every weight and bias is one dimension of the search; the cost of a particle is the network's
performance on the training samples, evaluated for the whole swarm at once with
:func:`mplcli.nn.network.forward_many`. The starting network (e.g. its Nguyen-Widrow weights,
clipped into the range) is seeded as the first particle, so the swarm never ends worse than
the network it was given. One epoch is one swarm iteration; the tracker records the swarm's
global best each epoch and stops the run (goal, epoch limit, early stopping, callback)
through the PSO library's callback.

PSO settings are the library's (the toolbox's) defaults except: the search range is
``[-weight_range, weight_range]`` in every dimension, the velocity limit a tenth of that
width, the inertia falls from 0.9 to 0.4 over the first 80% of the epochs, and the
dynamic-environment tracker is off (the cost does not change).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mplcli.nn.network import Architecture, forward, forward_many
from mplcli.nn.options import TrainOptions
from mplcli.nn.tracking import EpochTracker
from mplcli.pso.core import optimize
from mplcli.pso.options import PSOOptions
from mplcli.pso.result import EpochProgress

FloatArray = NDArray[np.float64]


def pso_options(arch: Architecture, opts: TrainOptions) -> PSOOptions:
    """The :class:`~mplcli.pso.options.PSOOptions` the ``pso`` trainer runs with."""
    bound = opts.weight_range
    return PSOOptions(
        dims=arch.n_params,
        particles=opts.particles,
        max_epochs=opts.epochs,
        inertia_end_epoch=max(1, int(0.8 * opts.epochs)),
        lower=-bound,
        upper=bound,
        max_velocity=0.2 * bound,
        track=False,
    )


def run_pso(
    arch: Architecture,
    params: FloatArray,
    xn: FloatArray,
    tn: FloatArray,
    opts: TrainOptions,
    tracker: EpochTracker,
    rng: np.random.Generator,
) -> str:
    """Train from ``params`` on normalized data; return the stop reason."""
    perf = opts.performance_function()

    def cost(positions: FloatArray) -> FloatArray:
        return perf.values(forward_many(arch, positions, xn) - tn, positions)

    start = np.clip(params, -opts.weight_range, opts.weight_range)
    reason = tracker.observe(start, perf.value(forward(arch, start, xn) - tn, start))
    if reason is not None:
        return reason
    stop: list[str] = []

    def on_epoch(progress: EpochProgress) -> bool:
        why = tracker.observe(progress.best_position, progress.best_value)
        if why is not None:
            stop.append(why)
        return why is not None

    result = optimize(cost, pso_options(arch, opts), rng, seed_positions=start, callback=on_epoch)
    if stop:
        return stop[0]
    return "stagnation" if result.stop_reason == "stagnation" else "max_epochs"
