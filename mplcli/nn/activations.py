"""Transfer (activation) functions, named as in MATLAB's Neural Network Toolbox.

Each activation maps the net input ``n`` of a layer to its output ``a`` and gives the
derivative ``da/dn`` from ``n`` and ``a`` (whichever is cheaper), element by element.

=========  =======================  ==============  =====================
name       a(n)                     output range    da/dn
=========  =======================  ==============  =====================
tansig     tanh(n)                  (-1, 1)         1 - a**2
logsig     1 / (1 + exp(-n))        (0, 1)          a (1 - a)
radbas     exp(-n**2)               (0, 1]          -2 n a
purelin    n                        unbounded       1
=========  =======================  ==============  =====================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import expit

from mplcli.errors import MplcliError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Activation:
    """One transfer function.

    Attributes
    ----------
    name : str
        MATLAB name (``tansig``, ``logsig``, ``radbas``, ``purelin``).
    value : callable
        ``value(n) -> a``.
    derivative : callable
        ``derivative(n, a) -> da/dn``.
    active_input_range : tuple of float
        Net inputs over which the function is not saturated; Nguyen-Widrow initialization
        spreads the neurons over it. Infinite for ``purelin``.
    output_range : tuple of float
        Range of the outputs, used as the input range of the next layer when it is
        initialized (``purelin``'s unbounded outputs are taken as [-1, 1]).
    """

    name: str
    value: Callable[[FloatArray], FloatArray]
    derivative: Callable[[FloatArray, FloatArray], FloatArray]
    active_input_range: tuple[float, float]
    output_range: tuple[float, float]


def _tansig(n: FloatArray) -> FloatArray:
    return np.tanh(n)


def _logsig(n: FloatArray) -> FloatArray:
    return np.asarray(expit(n), dtype=np.float64)


def _radbas(n: FloatArray) -> FloatArray:
    return np.exp(-(n * n))


def _purelin(n: FloatArray) -> FloatArray:
    return n


ACTIVATIONS: dict[str, Activation] = {
    "tansig": Activation("tansig", _tansig, lambda n, a: 1.0 - a * a, (-2.0, 2.0), (-1.0, 1.0)),
    "logsig": Activation("logsig", _logsig, lambda n, a: a * (1.0 - a), (-4.0, 4.0), (0.0, 1.0)),
    "radbas": Activation("radbas", _radbas, lambda n, a: -2.0 * n * a, (-2.0, 2.0), (0.0, 1.0)),
    "purelin": Activation(
        "purelin", _purelin, lambda n, a: np.ones_like(n), (-np.inf, np.inf), (-1.0, 1.0)
    ),
}


def get_activation(name: str) -> Activation:
    """Return the activation called ``name``.

    Raises
    ------
    MplcliError
        If ``name`` is not one of :data:`ACTIVATIONS`.
    """
    try:
        return ACTIVATIONS[name]
    except KeyError:
        known = ", ".join(sorted(ACTIVATIONS))
        raise MplcliError(f"unknown activation {name!r}: expected one of {known}") from None
