"""The trajectory engine: fly POST-style decks (a 3-DOF point mass over oblate, rotating Mars).

Layers inside the engine (data flows one way):

- :mod:`.frames`: frames and sign conventions (the one place they are written down);
- :mod:`.layout`: slot indices shared by compiler and kernel;
- :mod:`.program`: :func:`compile_deck` turns a :class:`~mplcli.deck.Deck` into an
  immutable :class:`FlightProgram` (event structure + numeric values);
- :mod:`.dynamics` and :mod:`.integrator`: the numba-compiled numeric core (arrays in,
  arrays out, SI; no I/O); :mod:`.ground`: the terrain under the vehicle (``hagl``);
- :mod:`.api`: :func:`fly` and :func:`fly_batch`; :mod:`.result`: what they return.

The engine reads decks and returns numbers; it never prints, and the only files it reads
are the terrain files a deck names (when the deck is compiled).
"""

from mplcli.engine.api import fly, fly_batch, run_kernel, stack_decks, values_matrix
from mplcli.engine.program import (
    FlightProgram,
    compile_deck,
    format_key,
    parse_key,
    with_integrator,
)
from mplcli.engine.result import BatchResult, EventRecord, Trajectory

__all__ = [
    "BatchResult",
    "EventRecord",
    "FlightProgram",
    "Trajectory",
    "compile_deck",
    "fly",
    "fly_batch",
    "format_key",
    "parse_key",
    "run_kernel",
    "stack_decks",
    "values_matrix",
    "with_integrator",
]
