"""Feed-forward networks: architecture, flat parameter vector, forward pass, initialization.

Data are row-major: ``x`` has shape ``(n_samples, n_inputs)`` and the network's output
``(n_samples, n_outputs)`` (MATLAB keeps samples in columns; here they are rows).

Layer ``k`` computes ``a_k = f_k(a_{k-1} @ W_k.T + b_k)`` with ``W_k`` of shape
``(size_k, size_{k-1})``, as in MATLAB (one row of weights per neuron). All weights and biases
live in one flat vector, layer by layer, ``[W_1.ravel(), b_1, W_2.ravel(), b_2, ...]``, so an
optimizer works on a single vector; :func:`unpack` returns views of it per layer.

The network sees normalized data only: inputs are mapped to [-1, 1] by the network's input
:class:`~mplcli.nn.normalize.MinMaxMap` and its outputs are mapped back by the output map.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mplcli.errors import MplcliError
from mplcli.nn.activations import get_activation
from mplcli.nn.normalize import MinMaxMap, fit_minmax

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Layer:
    """One layer: ``size`` neurons with transfer function ``activation``."""

    size: int
    activation: str = "tansig"

    def __post_init__(self) -> None:
        if not isinstance(self.size, int | np.integer) or self.size < 1:
            raise MplcliError(f"layer size must be a positive integer, got {self.size!r}")
        get_activation(self.activation)  # raises on an unknown name


@dataclass(frozen=True)
class Architecture:
    """The shape of a network: number of inputs and its layers, the last being the output.

    Examples
    --------
    The toolbox's sine demo, 1-8-1 with a tansig hidden layer and a linear output:

    >>> Architecture(1, (Layer(8, "tansig"), Layer(1, "purelin"))).n_params
    25
    """

    n_inputs: int
    layers: tuple[Layer, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.n_inputs, int | np.integer) or self.n_inputs < 1:
            raise MplcliError(f"n_inputs must be a positive integer, got {self.n_inputs!r}")
        object.__setattr__(self, "layers", tuple(self.layers))
        if not self.layers:
            raise MplcliError("a network needs at least one layer (the output layer)")
        for layer in self.layers:
            if not isinstance(layer, Layer):
                raise MplcliError(f"layers must be Layer objects, got {layer!r}")

    @classmethod
    def feedforward(
        cls,
        n_inputs: int,
        hidden: tuple[int, ...] | list[int],
        n_outputs: int,
        hidden_activation: str = "tansig",
        output_activation: str = "purelin",
    ) -> Architecture:
        """The classic function-approximation network (tansig hidden, linear output)."""
        layers = [Layer(int(s), hidden_activation) for s in hidden]
        return cls(n_inputs, (*layers, Layer(n_outputs, output_activation)))

    @property
    def n_outputs(self) -> int:
        """Number of network outputs (size of the last layer)."""
        return self.layers[-1].size

    @property
    def sizes(self) -> tuple[int, ...]:
        """``(n_inputs, size_1, ..., n_outputs)``."""
        return (self.n_inputs, *(layer.size for layer in self.layers))

    @property
    def n_params(self) -> int:
        """Length of the flat parameter vector (all weights and biases)."""
        s = self.sizes
        return sum(s[k + 1] * (s[k] + 1) for k in range(len(self.layers)))

    def slices(self) -> list[tuple[slice, slice]]:
        """For each layer, the slices of the flat vector holding its weights and biases."""
        out = []
        start = 0
        s = self.sizes
        for k in range(len(self.layers)):
            n_w = s[k + 1] * s[k]
            out.append((slice(start, start + n_w), slice(start + n_w, start + n_w + s[k + 1])))
            start += n_w + s[k + 1]
        return out

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form."""
        return {
            "n_inputs": int(self.n_inputs),
            "layers": [{"size": int(la.size), "activation": la.activation} for la in self.layers],
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Architecture:
        """Rebuild an architecture written by :meth:`to_dict`."""
        try:
            layers = tuple(Layer(int(la["size"]), str(la["activation"])) for la in data["layers"])
            return cls(int(data["n_inputs"]), layers)
        except (KeyError, TypeError, ValueError) as exc:
            raise MplcliError(f"architecture: expected n_inputs and layers ({exc})") from None


def unpack(arch: Architecture, params: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
    """Views ``(W_k, b_k)`` of the flat vector ``params``, one per layer (no copies)."""
    params = check_params(arch, params)
    s = arch.sizes
    return [
        (params[w].reshape(s[k + 1], s[k]), params[b]) for k, (w, b) in enumerate(arch.slices())
    ]


def check_params(arch: Architecture, params: FloatArray) -> FloatArray:
    """Return ``params`` as a float64 vector of the right length or raise MplcliError."""
    params = np.asarray(params, dtype=np.float64)
    if params.shape != (arch.n_params,):
        raise MplcliError(
            f"parameter vector: expected shape ({arch.n_params},) for sizes {arch.sizes}, "
            f"got {params.shape}"
        )
    return params


def forward_layers(
    arch: Architecture, params: FloatArray, xn: FloatArray
) -> list[tuple[FloatArray, FloatArray]]:
    """Net inputs and outputs ``(n_k, a_k)`` of every layer for normalized inputs ``xn``."""
    out = []
    a = xn
    for (w, b), layer in zip(unpack(arch, params), arch.layers, strict=True):
        n = a @ w.T + b
        a = get_activation(layer.activation).value(n)
        out.append((n, a))
    return out


def forward(arch: Architecture, params: FloatArray, xn: FloatArray) -> FloatArray:
    """Normalized outputs for normalized inputs ``xn`` (shape ``(n_samples, n_inputs)``)."""
    return forward_layers(arch, params, xn)[-1][1]


def forward_many(arch: Architecture, params: FloatArray, xn: FloatArray) -> FloatArray:
    """Forward pass for a stack of parameter vectors at once (e.g. a particle swarm).

    Parameters
    ----------
    params : ndarray, shape (n_sets, n_params)
    xn : ndarray, shape (n_samples, n_inputs)

    Returns
    -------
    ndarray, shape (n_sets, n_samples, n_outputs)
    """
    params = np.asarray(params, dtype=np.float64)
    if params.ndim != 2 or params.shape[1] != arch.n_params:
        raise MplcliError(
            f"expected parameter sets of shape (m, {arch.n_params}), got {params.shape}"
        )
    m = params.shape[0]
    s = arch.sizes
    a = np.broadcast_to(xn, (m, *xn.shape))
    for k, ((ws, bs), layer) in enumerate(zip(arch.slices(), arch.layers, strict=True)):
        w = params[:, ws].reshape(m, s[k + 1], s[k])
        n = a @ w.transpose(0, 2, 1) + params[:, None, bs]
        a = get_activation(layer.activation).value(n)
    return np.asarray(a)


@dataclass(frozen=True, eq=False)
class Network:
    """A feed-forward network with its weights and normalization.

    Build one with :func:`create_network`; trainers return new instances
    (:meth:`with_params`), a network is never changed in place.

    Attributes
    ----------
    architecture : Architecture
    params : ndarray, shape (architecture.n_params,)
        Flat weights and biases (read-only).
    input_map, output_map : MinMaxMap
        ``mapminmax`` settings for inputs and outputs.
    data_sha256 : str
        Hash of the data the network was last trained on (:func:`mplcli.nn.io.data_hash`);
        empty for an untrained network.
    """

    architecture: Architecture
    params: FloatArray
    input_map: MinMaxMap
    output_map: MinMaxMap
    data_sha256: str = ""

    def __post_init__(self) -> None:
        params = np.array(check_params(self.architecture, self.params), dtype=np.float64)
        params.setflags(write=False)
        object.__setattr__(self, "params", params)
        if self.input_map.n_features != self.architecture.n_inputs:
            raise MplcliError(
                f"input normalization has {self.input_map.n_features} columns, "
                f"the network {self.architecture.n_inputs} inputs"
            )
        if self.output_map.n_features != self.architecture.n_outputs:
            raise MplcliError(
                f"output normalization has {self.output_map.n_features} columns, "
                f"the network {self.architecture.n_outputs} outputs"
            )

    def with_params(self, params: FloatArray, data_sha256: str | None = None) -> Network:
        """A copy with new parameters (and optionally a new training-data hash)."""
        sha = self.data_sha256 if data_sha256 is None else data_sha256
        return replace(self, params=np.array(params, dtype=np.float64), data_sha256=sha)

    def weights(self) -> list[tuple[FloatArray, FloatArray]]:
        """Read-only views ``(W_k, b_k)`` per layer."""
        return unpack(self.architecture, self.params)

    def predict(self, x: FloatArray) -> FloatArray:
        """Outputs in original units for inputs ``x`` of shape ``(n_samples, n_inputs)``."""
        x = check_inputs(self.architecture, x)
        yn = forward(self.architecture, self.params, self.input_map.apply(x))
        return self.output_map.reverse(yn)


def check_inputs(arch: Architecture, x: FloatArray, name: str = "inputs") -> FloatArray:
    """``x`` as a finite float64 array of shape ``(n_samples, n_inputs)`` or MplcliError."""
    return _check_matrix(x, arch.n_inputs, name)


def check_targets(arch: Architecture, y: FloatArray, n_samples: int) -> FloatArray:
    """``y`` as a finite float64 array of shape ``(n_samples, n_outputs)`` or MplcliError."""
    y = _check_matrix(y, arch.n_outputs, "targets")
    if y.shape[0] != n_samples:
        raise MplcliError(f"targets have {y.shape[0]} rows but inputs have {n_samples}")
    return y


def _check_matrix(x: FloatArray, n_cols: int, name: str) -> FloatArray:
    try:
        x = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MplcliError(f"{name}: not a numeric array ({exc})") from None
    if x.ndim != 2 or x.shape[1] != n_cols or x.shape[0] == 0:
        raise MplcliError(f"{name}: expected shape (n_samples, {n_cols}), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise MplcliError(f"{name}: holds NaN or infinite values")
    return x


def nguyen_widrow(arch: Architecture, rng: np.random.Generator) -> FloatArray:
    """Initial parameters by the Nguyen-Widrow rule (as MATLAB's ``initnw``).

    For a layer of ``S`` neurons with ``R`` inputs and a saturating transfer function, the
    weight rows get random directions and length ``0.7 * S**(1/R)``, and the biases spread
    the neurons' active regions evenly over the inputs' range. Linear (``purelin``) layers
    get uniform weights and biases in [-1, 1]. Inputs of the first layer are taken to lie in
    [-1, 1] (they are normalized); those of later layers in the previous layer's output
    range. The same generator state gives the same vector, bit for bit.
    """
    s = arch.sizes
    parts: list[FloatArray] = []
    in_range = (-1.0, 1.0)
    for k, layer in enumerate(arch.layers):
        n_out, n_in = s[k + 1], s[k]
        act = get_activation(layer.activation)
        w = rng.uniform(-1.0, 1.0, size=(n_out, n_in))
        if np.all(np.isfinite(act.active_input_range)):
            mag = 0.7 * n_out ** (1.0 / n_in)
            norms = np.sqrt(np.sum(w * w, axis=1, keepdims=True))
            w = mag * w / np.where(norms > 0.0, norms, 1.0)
            b = mag * np.linspace(-1.0, 1.0, n_out) * np.sign(w[:, 0]) if n_out > 1 else np.zeros(1)
            lo, hi = act.active_input_range
            w, b = w * (hi - lo) / 2.0, b * (hi - lo) / 2.0 + (hi + lo) / 2.0
        else:
            b = rng.uniform(-1.0, 1.0, size=n_out)
        # Map from inputs in [-1, 1] to inputs in this layer's actual input range.
        gain = 2.0 / (in_range[1] - in_range[0])
        shift = 1.0 - in_range[1] * gain
        b = b + w.sum(axis=1) * shift
        w = w * gain
        parts += [w.ravel(), b]
        in_range = act.output_range
    return np.concatenate(parts)


def create_network(
    arch: Architecture, x: FloatArray, y: FloatArray, rng: np.random.Generator
) -> Network:
    """A new network for data ``x -> y``: normalization fitted to them, Nguyen-Widrow weights.

    Parameters
    ----------
    arch : Architecture
    x : ndarray, shape (n_samples, arch.n_inputs)
    y : ndarray, shape (n_samples, arch.n_outputs)
    rng : numpy.random.Generator
        The only source of randomness.
    """
    x = check_inputs(arch, x)
    y = check_targets(arch, y, x.shape[0])
    return Network(arch, nguyen_widrow(arch, rng), fit_minmax(x), fit_minmax(y))
