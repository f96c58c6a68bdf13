"""Limited-memory BFGS training through ``scipy.optimize.minimize(method="L-BFGS-B")``.

Not one of the seed's toolbox trainers: a quasi-Newton method on the backpropagated
gradient (:func:`mplcli.nn.backprop.gradient`) that needs only O(n_params) memory, so it
trains the large ANNTraG networks (tens of thousands of weights, tens of thousands of
samples) that Levenberg-Marquardt cannot hold and gradient descent needs thousands of
epochs for. One epoch is one L-BFGS iteration; the tracker records it (and early stopping
stops the solver) from the iteration callback.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from mplcli.nn.backprop import gradient
from mplcli.nn.network import Architecture
from mplcli.nn.options import TrainOptions
from mplcli.nn.tracking import EpochTracker, StopTraining

FloatArray = NDArray[np.float64]


def run_lbfgs(
    arch: Architecture,
    params: FloatArray,
    xn: FloatArray,
    tn: FloatArray,
    opts: TrainOptions,
    tracker: EpochTracker,
) -> str:
    """Train from ``params`` on normalized data; return the stop reason."""
    perf = opts.performance_function()
    last: dict[str, float] = {}

    def fun(p: FloatArray) -> tuple[float, FloatArray]:
        value, grad = gradient(arch, p, xn, tn, perf)
        last["value"], last["grad"] = value, float(np.linalg.norm(grad))
        return value, grad

    p0 = np.array(params, dtype=np.float64)
    value0, grad0 = gradient(arch, p0, xn, tn, perf)
    reason = tracker.observe(p0, value0, float(np.linalg.norm(grad0)))
    if reason is not None:
        return reason

    def callback(xk: FloatArray) -> None:
        # minimize calls this after each iteration, with the function last evaluated at xk
        why = tracker.observe(np.array(xk), last["value"], last["grad"])
        if why is not None:
            raise StopTraining(why)

    try:
        result = minimize(
            fun,
            p0,
            jac=True,
            method="L-BFGS-B",
            callback=callback,
            options={"maxiter": opts.epochs + 1, "maxfun": 20 * (opts.epochs + 1),
                     "ftol": 0.0, "gtol": opts.min_grad, "maxcor": 20},
        )  # fmt: skip
    except StopTraining as stop:
        return stop.reason
    if tracker.last_params is None or not np.array_equal(tracker.last_params, result.x):
        value, grad = gradient(arch, result.x, xn, tn, perf)
        reason = tracker.observe(result.x, value, float(np.linalg.norm(grad)))
        if reason is not None:
            return reason
    return "converged" if result.success else "max_evaluations"
