"""The five velocity rules of the seed's toolbox, as coefficients of one update equation.

Every variant is the same update with different numbers::

    v' = chi * (w(k) * v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x))

=========  ==========================================  =====================  ======
variant    inertia ``w(k)``                            ``c1``, ``c2``         ``chi``
=========  ==========================================  =====================  ======
common     0.9 -> 0.4 linearly, epochs 1..1500 (opts)  options, default 2, 2  1
trelea1    0.6                                         1.7, 1.7               1
trelea2    0.729                                       1.494, 1.494           1
clerc      1                                           options, default 2.05  see below
hassan     0.5                                         1.5, 1.5               1
=========  ==========================================  =====================  ======

Clerc's type 1'' constriction: with ``phi = c1 + c2``, ``chi = 2 kappa / |2 - phi -
sqrt(phi^2 - 4 phi)|`` when ``phi > 4`` and ``chi = kappa`` otherwise. (The toolbox listing
typed ``pi`` for ``phi`` in the denominator; this uses ``phi``.) The toolbox fed it its
Common defaults ``c1 = c2 = 2``, which give ``chi = 1``: no damping, only the velocity limit
holds the swarm (1 run in 100 solved f6 that way). Here Clerc defaults to
``c1 = c2 = 2.05``, the classic ``chi = 0.7298``; pass ``c1 = c2 = 2`` for the toolbox's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mplcli.pso.options import PSOOptions

#: Fixed (w, c1, c2) of the variants that carry their own constants.
FIXED_CONSTANTS: dict[str, tuple[float, float, float]] = {
    "trelea1": (0.6, 1.7, 1.7),
    "trelea2": (0.729, 1.494, 1.494),
    "hassan": (0.5, 1.5, 1.5),
}

#: Default c1 = c2 of the variants that take them from the options.
DEFAULT_ACCELERATION: dict[str, float] = {"common": 2.0, "clerc": 2.05}


@dataclass(frozen=True)
class Coefficients:
    """The numbers of the velocity update for one whole run.

    ``inertia[k - 1]`` is the inertia weight used in epoch ``k`` (1-based).
    """

    chi: float
    c1: float
    c2: float
    inertia: NDArray[np.float64]

    def at(self, epoch: int) -> tuple[float, float, float, float]:
        """Return ``(chi, w, c1, c2)`` for 1-based ``epoch``."""
        return self.chi, float(self.inertia[epoch - 1]), self.c1, self.c2


def clerc_constriction(phi: float, kappa: float = 1.0) -> float:
    """Return Clerc's constriction factor ``chi`` for ``phi = c1 + c2``."""
    if phi <= 4.0:
        return kappa
    return 2.0 * kappa / abs(2.0 - phi - math.sqrt(phi * phi - 4.0 * phi))


def linear_inertia(start: float, end: float, end_epoch: int, epochs: int) -> NDArray[np.float64]:
    """Inertia per epoch 1..``epochs``: ``start`` at epoch 1, ``end`` from ``end_epoch`` on."""
    k = np.arange(1, epochs + 1, dtype=float)
    if end_epoch <= 1:
        return np.full(epochs, float(end))
    w = start + (end - start) * (k - 1.0) / (end_epoch - 1.0)
    return np.where(k <= end_epoch, w, end)


def coefficients(options: PSOOptions) -> Coefficients:
    """Build the velocity-update coefficients of ``options.variant`` for every epoch."""
    epochs = options.max_epochs
    if options.variant in DEFAULT_ACCELERATION:
        default = DEFAULT_ACCELERATION[options.variant]
        c1 = default if options.c1 is None else options.c1
        c2 = default if options.c2 is None else options.c2
        if options.variant == "clerc":
            return Coefficients(clerc_constriction(c1 + c2, options.kappa), c1, c2, np.ones(epochs))
        w = linear_inertia(
            options.inertia_start, options.inertia_end, options.inertia_end_epoch, epochs
        )
        return Coefficients(1.0, c1, c2, w)
    w0, c1, c2 = FIXED_CONSTANTS[options.variant]
    return Coefficients(1.0, c1, c2, np.full(epochs, w0))
