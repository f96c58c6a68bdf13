"""Particle swarm optimization: the seed's PSO toolbox, complete, over a vectorized cost.

No dependency on the engine or the deck: a cost is any ``cost(X) -> values`` with ``X`` of
shape ``(rows, dims)``.

Example
-------
>>> from mplcli.pso import PSOOptions, optimize, make_function
>>> opts = PSOOptions(dims=2, variant="common", boundary="bounce")
>>> result = optimize(make_function("f6", 2), opts, rng=7)
>>> result.stop_reason, result.best_value < 1e-9
('stagnation', True)

Modules: :mod:`~mplcli.pso.options` (settings), :mod:`~mplcli.pso.core` (the loop),
:mod:`~mplcli.pso.variants`, :mod:`~mplcli.pso.boundary`, :mod:`~mplcli.pso.functions`,
:mod:`~mplcli.pso.dynamic` (moving functions).
"""

from __future__ import annotations

import numpy as np

from mplcli.errors import MplcliError
from mplcli.pso.boundary import BOUNDARIES, get_boundary
from mplcli.pso.core import EpochAware, optimize, velocity_update
from mplcli.pso.functions import FUNCTIONS, function_info, make_function
from mplcli.pso.options import BOUNDARY_NAMES, MODES, VARIANT_NAMES, PSOOptions
from mplcli.pso.result import EpochProgress, PSOResult
from mplcli.pso.variants import Coefficients, clerc_constriction, coefficients


def run_seeds(seed: int, runs: int) -> list[int]:
    """Per-run seeds for ``runs`` runs from one ``seed``.

    Run ``r`` uses ``SeedSequence(seed).spawn(runs)[r].generate_state(1)[0]`` (a 32-bit
    integer), so the runs are independent streams, the same ``seed`` always gives the same
    runs, and the first ``r`` runs do not depend on ``runs``. Pass a returned seed to
    :func:`optimize` to repeat that run alone.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise MplcliError(f"seed must be a non-negative integer, got {seed!r}")
    if runs < 1:
        raise MplcliError(f"runs must be >= 1, got {runs}")
    children = np.random.SeedSequence(seed).spawn(runs)
    return [int(child.generate_state(1)[0]) for child in children]


__all__ = [
    "BOUNDARIES",
    "BOUNDARY_NAMES",
    "FUNCTIONS",
    "MODES",
    "VARIANT_NAMES",
    "Coefficients",
    "EpochAware",
    "EpochProgress",
    "PSOOptions",
    "PSOResult",
    "clerc_constriction",
    "coefficients",
    "function_info",
    "get_boundary",
    "make_function",
    "optimize",
    "run_seeds",
    "velocity_update",
]
