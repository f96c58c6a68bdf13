"""Analytic derivatives by backpropagation: the performance gradient and the Jacobian.

Both work on normalized data and the flat parameter vector of :mod:`mplcli.nn.network`.
With ``delta_k = d perf / d n_k`` (the sensitivity of layer ``k``'s net input)::

    delta_L     = d perf / d a_L * f_L'(n_L)
    delta_{k-1} = (delta_k @ W_k) * f_{k-1}'(n_{k-1})
    dW_k = delta_k.T @ a_{k-1},   db_k = sum over samples of delta_k

:func:`output_jacobian` runs the same recursion once per output with the samples kept apart,
giving ``d y[s, j] / d params`` for every sample ``s`` and output ``j``: the residual
Jacobian that Levenberg-Marquardt needs (no finite differences).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError
from mplcli.nn.activations import get_activation
from mplcli.nn.network import Architecture, check_params, forward_layers, unpack
from mplcli.nn.performance import Performance

FloatArray = NDArray[np.float64]

#: Largest Jacobian (in bytes) :func:`output_jacobian` will build.
MAX_JACOBIAN_BYTES = 2 * 1024**3


def gradient(
    arch: Architecture, params: FloatArray, xn: FloatArray, tn: FloatArray, perf: Performance
) -> tuple[float, FloatArray]:
    """Performance and its gradient with respect to the flat parameters.

    Parameters
    ----------
    arch : Architecture
    params : ndarray, shape (arch.n_params,)
    xn, tn : ndarray
        Normalized inputs ``(n_samples, n_inputs)`` and targets ``(n_samples, n_outputs)``.
    perf : Performance

    Returns
    -------
    value : float
    grad : ndarray, shape (arch.n_params,)
    """
    params = check_params(arch, params)
    layers = forward_layers(arch, params, xn)
    e = layers[-1][1] - tn
    value = perf.value(e, params)
    grad = perf.grad_params(params, e.size)  # a fresh array: filled in below
    weights = unpack(arch, params)
    d_a = perf.grad_errors(e, params.size)
    for k in range(len(arch.layers) - 1, -1, -1):
        n, a = layers[k]
        delta = d_a * get_activation(arch.layers[k].activation).derivative(n, a)
        a_prev = xn if k == 0 else layers[k - 1][1]
        w_slice, b_slice = arch.slices()[k]
        grad[w_slice] += (delta.T @ a_prev).ravel()
        grad[b_slice] += delta.sum(axis=0)
        if k:
            d_a = delta @ weights[k][0]
    return value, grad


def output_jacobian(
    arch: Architecture, params: FloatArray, xn: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Normalized outputs and their Jacobian with respect to the flat parameters.

    Returns
    -------
    yn : ndarray, shape (n_samples, n_outputs)
    jac : ndarray, shape (n_samples, n_outputs, n_params)
        ``jac[s, j, p] = d yn[s, j] / d params[p]``.

    Raises
    ------
    MplcliError
        If the Jacobian would exceed :data:`MAX_JACOBIAN_BYTES` (train such a network with
        gradient descent instead).
    """
    params = check_params(arch, params)
    n_samples, n_out = xn.shape[0], arch.n_outputs
    size = n_samples * n_out * arch.n_params * 8
    if size > MAX_JACOBIAN_BYTES:
        raise MplcliError(
            f"Levenberg-Marquardt Jacobian would take {size / 1024**3:.1f} GiB "
            f"({n_samples} samples x {n_out} outputs x {arch.n_params} parameters): "
            "use the gdm or pso trainer for a network or data set this large"
        )
    layers = forward_layers(arch, params, xn)
    weights = unpack(arch, params)
    jac = np.zeros((n_samples, n_out, arch.n_params))
    # d_a[s, j, i]: derivative of output j of sample s with respect to a_k[s, i].
    d_a = np.broadcast_to(np.eye(n_out), (n_samples, n_out, n_out))
    for k in range(len(arch.layers) - 1, -1, -1):
        n, a = layers[k]
        delta = d_a * get_activation(arch.layers[k].activation).derivative(n, a)[:, None, :]
        a_prev = xn if k == 0 else layers[k - 1][1]
        w_slice, b_slice = arch.slices()[k]
        jac[:, :, w_slice] = (delta[:, :, :, None] * a_prev[:, None, None, :]).reshape(
            n_samples, n_out, -1
        )
        jac[:, :, b_slice] = delta
        if k:
            d_a = delta @ weights[k][0]
    return layers[-1][1], jac
