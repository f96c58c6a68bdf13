"""Batch gradient descent with momentum (MATLAB's ``traingdm``)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mplcli.nn.backprop import gradient
from mplcli.nn.network import Architecture
from mplcli.nn.options import TrainOptions
from mplcli.nn.tracking import EpochTracker

FloatArray = NDArray[np.float64]


def run_gdm(
    arch: Architecture,
    params: FloatArray,
    xn: FloatArray,
    tn: FloatArray,
    opts: TrainOptions,
    tracker: EpochTracker,
) -> str:
    """Train from ``params`` on normalized data; return the stop reason.

    Each epoch takes the backpropagated gradient ``g`` of the whole batch and steps
    ``dx = momentum * dx_prev - learning_rate * (1 - momentum) * g``.
    """
    perf = opts.performance_function()
    p = np.array(params, dtype=np.float64)
    step = np.zeros_like(p)
    lr, mc = opts.learning_rate, opts.momentum
    while True:
        value, grad = gradient(arch, p, xn, tn, perf)
        reason = tracker.observe(p, value, float(np.linalg.norm(grad)))
        if reason is not None:
            return reason
        step = mc * step - lr * (1.0 - mc) * grad
        p = p + step
