"""Closed-loop guidance on the MPL deck: which laws there are, and the deck that flies them.

:data:`GUIDANCE` names the guidance choices; :func:`guided_deck` turns a deck with the MPL
event structure (``decks/mpl.inp``, the MPL template's decks, a dispersed case's deck)
into the deck that flies the chosen one. The laws themselves run inside the engine loop
(:mod:`mplcli.engine.guidance`): the deck only says when each law takes over (``guidm``),
at what rate (``guidhz``) and with which parameters (``gpar``).

- ``open``: the deck's own open-loop controls (the deck unchanged);
- ``replan``: the parafoil law from the fire-wire (event 25) to the jettison (event 250),
  the open-loop bank events neutralized; the powered law from the jettison to touchdown,
  the engine lit at the jettison and steered by relative Euler angles (``iguid(1) = 2``),
  the open-loop thrust events (255, 260, 265) removed;
- ``powered``: the deck's open-loop bank schedule to the jettison, then the powered law.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

from mplcli.deck import Deck
from mplcli.deck.model import Event, InputValue, Table, frozen_map
from mplcli.engine import guidance as G
from mplcli.errors import MplcliError

#: The guidance choices: name -> one-line description.
GUIDANCE: Mapping[str, str] = MappingProxyType(
    {
        "open": "the deck's own open-loop controls (bank schedule and thrust events)",
        "replan": "parafoil predictor-corrector from the fire-wire, then the powered "
        "terminal-descent law from the jettison",
        "powered": "the deck's open-loop bank schedule, then the powered terminal-descent "
        "law from the jettison",
    }
)

#: The MPL events the closed-loop decks need: fire-wire, jettison, touchdown.
FIREWIRE, JETTISON, TOUCHDOWN = 25.0, 250.0, 499.0
#: The open-loop thrust events the powered law replaces.
THRUST_EVENTS = (255.0, 260.0, 265.0)
#: Inputs of an open-loop bank event that steer (removed when the parafoil law flies).
BANK_STEERING = ("bnkpc", "iguid")


@dataclass(frozen=True)
class Param:
    """A guidance parameter: its ``gpar`` element, default, unit and meaning."""

    index: int
    default: float
    unit: str
    meaning: str


#: Parafoil law parameters (``gpar`` at the fire-wire event); the jettison height and the
#: target come from the deck.
PARAFOIL_PARAMS: Mapping[str, Param] = MappingProxyType(
    {
        "jettison_height_m": Param(G.PF_HJET + 1, 1000.0, "m",
                                   "jettison height above altref (the deck's event 250)"),
        "aim_range_m": Param(G.PF_AIMBACK + 1, 600.0, "m",
                             "range short of the target to reach at the jettison"),
        "bank_max_deg": Param(G.PF_BANKMAX + 1, 60.0, "deg", "largest bank commanded"),
        "heading_gain": Param(G.PF_KHEAD + 1, 1.5, "deg/deg",
                              "bank per degree of heading error"),
        "final_approach_s": Param(G.PF_TFINAL + 1, 20.0, "s",
                                  "straight run at the target before the jettison"),
        "wind_north_mps": Param(G.PF_WN + 1, 0.0, "m/s", "north wind the law assumes"),
        "wind_east_mps": Param(G.PF_WE + 1, 0.0, "m/s", "east wind the law assumes"),
        "side_hysteresis_deg": Param(G.PF_HYST + 1, 30.0, "deg",
                                     "turning saved before the spiral changes side"),
        "loiter_deg": Param(G.PF_LOITER + 1, 100.0, "deg",
                            "heading off the line of sight while loitering"),
        "lift_drag": Param(G.PF_LD + 1, 1.0, "-", "lift-to-drag ratio assumed at first"),
        "jettison_density": Param(G.PF_RHO + 1, 0.012, "kg/m^3",
                                  "density assumed at the jettison height"),
        "canopy_scl_m2": Param(G.PF_SCL + 1, 54.42, "m^2",
                               "canopy area times lift coefficient (sref clt at event 25)"),
        "commit_spare_m": Param(G.PF_SPARE + 1, 300.0, "m",
                                "predicted spare height at which homing begins (plus 15 % "
                                "of the height left)"),
        "final_bank_deg": Param(G.PF_FINALBANK + 1, 20.0, "deg",
                                "bank limit of the final approach"),
    }
)  # fmt: skip

#: Powered law parameters (``gpar`` at the jettison event); the thrust and the gimbal angles
#: come from the deck.
POWERED_PARAMS: Mapping[str, Param] = MappingProxyType(
    {
        "tilt_max_deg": Param(G.PW_TILT + 1, 40.0, "deg", "largest thrust tilt from vertical"),
        "eta_min": Param(G.PW_ETAMIN + 1, 0.1, "-", "smallest throttle (engine kept lit)"),
        "eta_max": Param(G.PW_ETAMAX + 1, 1.0, "-", "largest throttle"),
        "thrust_n": Param(G.PW_THRUST + 1, 2800.0, "N", "full vacuum thrust planned with"),
        "gimbal_pitch_deg": Param(G.PW_PI1T + 1, -90.0, "deg", "engine pitch pi1t"),
        "gimbal_yaw_deg": Param(G.PW_YI1T + 1, 0.0, "deg", "engine yaw yi1t"),
        "final_height_m": Param(G.PW_HF + 1, 25.0, "m",
                                "height of the final constant-rate vertical segment"),
        "final_rate_mps": Param(G.PW_VF + 1, 0.85, "m/s", "descent rate of the final segment"),
        "plan_fraction": Param(G.PW_MARGIN + 1, 0.92, "-",
                               "share of full thrust the time-to-go is planned for"),
        "pressure_loss_n": Param(G.PW_LOSS + 1, 110.0, "N",
                                 "thrust lost to the ambient pressure (ae1t p)"),
        "position_gain": Param(G.PW_KP + 1, 0.09, "1/s^2",
                               "final segment: horizontal offset (speed capped at 3 m/s)"),
        "velocity_gain": Param(G.PW_KD + 1, 0.6, "1/s", "final segment: horizontal velocity"),
        "rate_gain": Param(G.PW_KV + 1, 1.0, "1/s", "final segment: descent rate"),
        "coast_s": Param(G.PW_COAST + 1, 0.0, "s",
                         "coast look-ahead before the burn; 0: burn from the start"),
        "aim_north_m": Param(G.PW_AIMN + 1, 0.0, "m",
                             "aim point north of the target (a divert; 0: the target)"),
        "aim_east_m": Param(G.PW_AIME + 1, 0.0, "m", "aim point east of the target"),
        "aim_up_m": Param(G.PW_AIMH + 1, 0.0, "m",
                          "aim point's ground above the target's altref"),
    }
)  # fmt: skip


def _label(number: float) -> str:
    return str(int(number)) if float(number).is_integer() else repr(float(number))


def _check_structure(deck: Deck) -> None:
    numbers = {e.number for e in deck.events}
    missing = [n for n in (FIREWIRE, JETTISON, *THRUST_EVENTS, TOUCHDOWN) if n not in numbers]
    if missing:
        raise MplcliError(
            f"{deck.path}: closed-loop guidance needs the MPL event structure (fire-wire "
            f"25, jettison 250, thrust 255/260/265, touchdown 499); the deck has no event "
            f"{', '.join(_label(n) for n in missing)}"
        )
    jet = deck.event(JETTISON)
    if jet.criterion not in ("gdalt", "hagl") or jet.value is None:
        raise MplcliError(
            f"{deck.path}: event 250 (the jettison) must fire on gdalt or hagl, not "
            f"{jet.criterion!r}"
        )


def _first_inputs(deck: Deck) -> dict[str, InputValue]:
    return dict(deck.search, **deck.events[0].inputs)


def _number(value: object, default: float) -> float:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    return default


def _table_constant(deck: Deck, name: str, default: float) -> float:
    """The value of constant table ``name`` as first installed (``default`` if none)."""
    for event in deck.events:
        table: Table | None = event.tables.get(name)
        if table is not None and table.ndim == 0:
            return float(table.values[0])
        if table is not None:
            return float(max(table.values)) if table.ndim == 1 else default
    return default


def _gpar(spec: Mapping[str, Param], values: Mapping[str, float]) -> dict[int, float]:
    return {p.index: float(values.get(name, p.default)) for name, p in spec.items()}


def _with_inputs(event: Event, inputs: Mapping[str, InputValue]) -> Event:
    merged = dict(event.inputs)
    merged.update({k: (frozen_map(v) if isinstance(v, dict) else v) for k, v in inputs.items()})
    return replace(event, inputs=frozen_map(merged))


def _without(event: Event, names: tuple[str, ...]) -> Event:
    return replace(event, inputs=frozen_map({k: v for k, v in event.inputs.items()
                                             if k not in names}))  # fmt: skip


def guidance_params(deck: Deck, **params: float) -> tuple[dict[str, float], dict[str, float]]:
    """The parafoil and powered parameters for ``deck``: defaults, then what the deck says
    (jettison height, the canopy's ``sref clt`` at the fire-wire, thrust, gimbal angles),
    then ``params``.

    Raises
    ------
    MplcliError
        For a parameter neither law takes.
    """
    known = {**PARAFOIL_PARAMS, **POWERED_PARAMS}
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise MplcliError(
            f"guidance parameter {unknown[0]!r} is not known; the laws take: "
            + ", ".join(sorted(known))
        )
    altref = _number(_first_inputs(deck).get("altref"), 0.0)
    jet = deck.event(JETTISON)
    foil = {name: p.default for name, p in PARAFOIL_PARAMS.items()}
    # over a terrain the jettison fires on the height above the local ground itself
    foil["jettison_height_m"] = float(jet.value or 0.0) - (0.0 if jet.criterion == "hagl"
                                                            else altref)  # fmt: skip
    fire = deck.event(FIREWIRE)
    clt = fire.tables.get("clt")
    sref = _number(fire.inputs.get("sref"), 0.0)
    if clt is not None and clt.ndim == 0 and sref > 0.0 and float(clt.values[0]) > 0.0:
        foil["canopy_scl_m2"] = sref * float(clt.values[0])
    powered = {name: p.default for name, p in POWERED_PARAMS.items()}
    powered["thrust_n"] = _table_constant(deck, "tvc1t", powered["thrust_n"])
    powered["gimbal_pitch_deg"] = _table_constant(deck, "pi1t", powered["gimbal_pitch_deg"])
    powered["gimbal_yaw_deg"] = _table_constant(deck, "yi1t", powered["gimbal_yaw_deg"])
    for name, value in params.items():
        (foil if name in PARAFOIL_PARAMS else powered)[name] = float(value)
    return foil, powered


def guided_deck(deck: Deck, guidance: str, rate_hz: float = 10.0, *,
                firewire_s: float | None = None, **params: float) -> Deck:  # fmt: skip
    """``deck`` flown by the closed-loop ``guidance`` at ``rate_hz`` (see :data:`GUIDANCE`).

    ``params`` set the laws' parameters by name (:data:`PARAFOIL_PARAMS`,
    :data:`POWERED_PARAMS`). ``firewire_s`` (``replan`` only) fires the wire that many
    seconds after full inflation instead of at the deck's own time: the parafoil law
    spends any height it does not need in its loiter, so an early fire-wire only widens
    what the parafoil can reach. ``"open"`` returns ``deck`` unchanged.

    Raises
    ------
    MplcliError
        For an unknown guidance name or parameter, a rate outside (0, 100] Hz, a negative
        or non-finite ``firewire_s`` (or one given to a guidance that does not fly the
        parafoil), or a deck without the MPL event structure.
    """
    if guidance not in GUIDANCE:
        raise MplcliError(
            f"guidance {guidance!r} is not known; choose one of: {', '.join(GUIDANCE)}"
        )
    if guidance == "open":
        return deck
    if not 0.0 < float(rate_hz) <= 100.0:
        raise MplcliError(f"guidance rate {rate_hz!r} Hz: expected a rate in (0, 100] Hz")
    _check_structure(deck)
    if firewire_s is not None:
        if guidance != "replan":
            raise MplcliError(f"a fire-wire time is for the parafoil law (replan), not {guidance}")
        if not math.isfinite(firewire_s) or firewire_s < 0.0:
            raise MplcliError(f"fire-wire time {firewire_s!r} s: expected a time >= 0 s "
                              "after full inflation")  # fmt: skip
        if deck.event(FIREWIRE).criterion != "tdurp":
            raise MplcliError(f"event {_label(FIREWIRE)} is not timed by tdurp: its fire-wire "
                              "time cannot be set")  # fmt: skip
    foil, powered = guidance_params(deck, **params)
    events: list[Event] = []
    for event in deck.events:
        n = event.number
        if n in THRUST_EVENTS:
            continue  # the powered law flies the engine
        if guidance == "replan" and n == FIREWIRE:
            if firewire_s is not None:
                event = replace(event, value=float(firewire_s))
            event = _with_inputs(event, {
                "guidm": G.LAW_PARAFOIL, "guidhz": float(rate_hz),
                "gpar": _gpar(PARAFOIL_PARAMS, foil),
                "iguid": {6: 0, 7: 0, 8: 1}, "bnkpc": {1: 0.0, 2: 0.0},
            })  # fmt: skip
        elif guidance == "replan" and FIREWIRE < n < JETTISON:
            event = _without(event, BANK_STEERING)
        elif n == JETTISON:
            event = _with_inputs(event, {
                "guidm": G.LAW_POWERED, "guidhz": float(rate_hz),
                "gpar": _gpar(POWERED_PARAMS, powered),
                "iengmf": {1: 1}, "iwpf": {1: 1}, "iguid": {1: 2},
                "etapc": {1: powered["eta_min"]},
            })  # fmt: skip
        elif n == TOUCHDOWN:
            event = _with_inputs(event, {"guidm": G.LAW_NONE})
        events.append(event)
    return replace(deck, events=tuple(events))
