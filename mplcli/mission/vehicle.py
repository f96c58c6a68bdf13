"""The MPL vehicle's constants, read from its deck (``templates/mpl.inp.j2``), not restated.

:func:`mpl_vehicle` renders the template once per process and reads :class:`Vehicle` from
it: at the handoff 585.5 kg (2176.811 N) on a 13 m ballistic chute with the heat shield,
1937.297 N once the chute is open, a 276.702 N parafoil jettisoned at 1000 m above the
surface, and 100 kg (372 N) of propellant for one 2800 N engine (the numbers as the deck
sets them today; the code reads them from the deck).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from mplcli.deck import Deck, Event, parse_text
from mplcli.errors import MplcliError
from mplcli.mission.controls import control_space, render_state_text

#: Any handoff state: the vehicle does not depend on it.
_ANY_STATE = {"gdalt": 10000.0, "azvelr": 100.0, "gammar": -20.0, "gdlat": -15.8,
              "long": 93.7, "velr": 100.0}  # fmt: skip


@dataclass(frozen=True)
class Vehicle:
    """The lander as the MPL deck flies it (weights in N, as the deck's ``wgtsg``)."""

    #: at parachute deploy, heat shield on (the first event's ``wgtsg``)
    deploy_weight_n: float
    #: once the chute is fully open and the heat shield dropped (that event's ``wgtsg``)
    chute_weight_n: float
    #: the parafoil's weight, dropped at the jettison (``wjett``)
    parafoil_weight_n: float
    #: propellant load (the first event's ``wpropi``)
    propellant_n: float
    #: the chute's full diameter (m): the event criterion ``diamp1`` that ends inflation
    chute_diameter_m: float
    #: the chute's inflation parameter (the first event's ``parif(1)``)
    chute_inflation_parif: float
    #: the engine's vacuum thrust (the constant table ``tvc1t``)
    vacuum_thrust_n: float
    #: the deck's weight-to-mass factor (m/s^2): mass = weight / go
    go_mps2: float

    @property
    def lander_weight_n(self) -> float:
        """After the jettison, with full propellant: the open-chute weight less the parafoil."""
        return self.chute_weight_n - self.parafoil_weight_n

    @classmethod
    def from_deck(cls, deck: Deck) -> Vehicle:
        """Read the constants from an MPL-structured deck.

        Raises
        ------
        MplcliError
            When the deck lacks one of them (naming it).
        """
        first = {**deck.search, **deck.events[0].inputs}
        chute = _event(deck, lambda e: e.criterion == "diamp1", "a chute-inflated event "
                       "(criterion diamp1)")  # fmt: skip
        jettison = _event(deck, lambda e: "wjett" in e.inputs, "a jettison event (wjett)")
        thrust = next((e.tables["tvc1t"] for e in deck.events if "tvc1t" in e.tables), None)
        parif = first.get("parif")
        if thrust is None or thrust.ndim != 0:
            raise MplcliError(f"{deck.path}: no constant engine thrust table tvc1t")
        if not isinstance(parif, Mapping) or 1 not in parif:
            raise MplcliError(f"{deck.path}: the first event sets no parif(1)")
        return cls(
            deploy_weight_n=_number(deck, first, "wgtsg"),
            chute_weight_n=_number(deck, chute.inputs, "wgtsg"),
            parafoil_weight_n=_number(deck, jettison.inputs, "wjett"),
            propellant_n=_number(deck, first, "wpropi"),
            chute_diameter_m=float(chute.value or 0.0),
            chute_inflation_parif=float(parif[1]),
            vacuum_thrust_n=float(thrust.values[0]),
            go_mps2=_number(deck, first, "go"),
        )


def _event(deck: Deck, test: Callable[[Event], bool], what: str) -> Event:
    for ev in deck.events:
        if test(ev):
            return ev
    raise MplcliError(f"{deck.path}: no {what}")


def _number(deck: Deck, inputs: Mapping[str, object], name: str) -> float:
    value = inputs.get(name)
    if not isinstance(value, int | float):
        raise MplcliError(f"{deck.path}: no numeric {name}")
    return float(value)


@functools.cache
def any_state_text() -> str:
    """The bundled MPL template rendered for a fixed state with mid-box controls (what
    depends on neither: the vehicle, its engine, the events)."""
    lower, upper = control_space().arrays()
    return render_state_text(_ANY_STATE, 0.5 * (lower + upper))


@functools.cache
def mpl_vehicle() -> Vehicle:
    """The vehicle of the bundled MPL template (read once per process)."""
    return Vehicle.from_deck(parse_text(any_state_text(), "mpl.inp"))
