"""Small feed-forward neural networks on numpy and scipy (the seed's ANNTraG building block).

Typical use, the toolbox's sine demo::

    import numpy as np
    from mplcli.nn import Architecture, TrainOptions, create_network, train

    x = np.linspace(-np.pi, np.pi, 41)[:, None]
    arch = Architecture.feedforward(1, (8,), 1)  # tansig hidden, purelin output
    net = create_network(arch, x, np.sin(x), np.random.default_rng(0))
    net, record = train(net, x, np.sin(x), TrainOptions("lm", epochs=200), np.random.default_rng(0))
    y = net.predict(x)

Modules: :mod:`~mplcli.nn.activations`, :mod:`~mplcli.nn.normalize`,
:mod:`~mplcli.nn.network`, :mod:`~mplcli.nn.performance`, :mod:`~mplcli.nn.backprop`,
:mod:`~mplcli.nn.options`, :mod:`~mplcli.nn.training` (with the trainers
:mod:`~mplcli.nn.gdm`, :mod:`~mplcli.nn.lm`, :mod:`~mplcli.nn.pso_train`) and
:mod:`~mplcli.nn.io`. This package imports nothing from the engine, decks or pipeline.
"""

from mplcli.nn.activations import ACTIVATIONS, Activation, get_activation
from mplcli.nn.backprop import gradient, output_jacobian
from mplcli.nn.io import data_hash, load_network, save_network
from mplcli.nn.network import (
    Architecture,
    Layer,
    Network,
    create_network,
    forward,
    forward_many,
    nguyen_widrow,
    unpack,
)
from mplcli.nn.normalize import MinMaxMap, fit_minmax
from mplcli.nn.options import STOP_REASONS, TRAINERS, EpochInfo, TrainOptions, TrainRecord
from mplcli.nn.performance import Performance
from mplcli.nn.training import train

__all__ = [
    "ACTIVATIONS",
    "STOP_REASONS",
    "TRAINERS",
    "Activation",
    "Architecture",
    "EpochInfo",
    "Layer",
    "MinMaxMap",
    "Network",
    "Performance",
    "TrainOptions",
    "TrainRecord",
    "create_network",
    "data_hash",
    "fit_minmax",
    "forward",
    "forward_many",
    "get_activation",
    "gradient",
    "load_network",
    "nguyen_widrow",
    "output_jacobian",
    "save_network",
    "train",
    "unpack",
]
