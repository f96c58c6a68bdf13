"""Levenberg-Marquardt training (MATLAB's ``trainlm``) through ``scipy.optimize.least_squares``.

The performance is written as a sum of squared residuals (see
:meth:`mplcli.nn.performance.Performance.residual_scales`) and minimized by MINPACK's
Levenberg-Marquardt (``method="lm"``) with the analytic residual Jacobian from
:func:`mplcli.nn.backprop.output_jacobian`. MINPACK evaluates the Jacobian once per accepted
step, so each Jacobian call is one epoch: it is where the tracker records the epoch and where
early stopping interrupts the solver. The Jacobian holds ``n_samples * n_outputs * n_params``
numbers, so this trainer is for small networks (the seed hit the same wall).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from mplcli.errors import MplcliError
from mplcli.nn.backprop import output_jacobian
from mplcli.nn.network import Architecture, forward
from mplcli.nn.options import TrainOptions
from mplcli.nn.tracking import EpochTracker, StopTraining

FloatArray = NDArray[np.float64]


def run_lm(
    arch: Architecture,
    params: FloatArray,
    xn: FloatArray,
    tn: FloatArray,
    opts: TrainOptions,
    tracker: EpochTracker,
) -> str:
    """Train from ``params`` on normalized data; return the stop reason."""
    perf = opts.performance_function()
    n_params = arch.n_params
    c_e, c_w = perf.residual_scales(tn.size, n_params)
    n_residuals = tn.size + (n_params if c_w else 0)
    if n_residuals < n_params:
        raise MplcliError(
            f"trainer lm: {tn.size} training errors are fewer than the network's {n_params} "
            "parameters; give more samples, use performance msereg, or trainer gdm or pso"
        )

    def residuals(p: FloatArray) -> FloatArray:
        r = c_e * (forward(arch, p, xn) - tn).ravel()
        return np.concatenate([r, c_w * p]) if c_w else r

    def jacobian(p: FloatArray) -> FloatArray:
        yn, jac = output_jacobian(arch, p, xn)
        jr = c_e * jac.reshape(tn.size, n_params)
        r = c_e * (yn - tn).ravel()
        if c_w:
            jr = np.vstack([jr, c_w * np.eye(n_params)])
            r = np.concatenate([r, c_w * p])
        reason = tracker.observe(p, float(r @ r), float(np.linalg.norm(2.0 * jr.T @ r)))
        if reason is not None:
            raise StopTraining(reason)
        return jr

    tol = opts.lm_tolerance
    try:
        result = least_squares(
            residuals,
            np.array(params, dtype=np.float64),
            jac=jacobian,
            method="lm",
            ftol=tol,
            xtol=tol,
            gtol=tol,
            max_nfev=50 * (opts.epochs + 1),
        )
    except StopTraining as stop:
        return stop.reason
    # The solver's last accepted step had no Jacobian call: record it as an epoch.
    if tracker.last_params is None or not np.array_equal(tracker.last_params, result.x):
        r = residuals(result.x)
        reason = tracker.observe(result.x, float(r @ r))
        if reason is not None:
            return reason
    return "converged" if result.status > 0 else "max_evaluations"
