"""mplcli: a Mars precision-landing pipeline.

Layers, lowest first (a lower layer never imports a higher one):

- ``mplcli.deck``: the POST-style deck language (text -> typed, immutable deck).
- ``mplcli.engine`` and ``mplcli.environment``: the trajectory engine (deck -> numbers).
- ``mplcli.pso``: particle swarm optimization (no dependency on the engine).
- ``mplcli.commands`` and ``mplcli.cli``: the click interface, plots and reports.
"""

__version__ = "0.1.0"
