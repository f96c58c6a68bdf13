"""The seed's scenario study bound to the engine: one scenario deck per handoff state, its
``$search`` solved, the outcome as one row per deck.

Scenarios (bundled templates ``templates/scen_*.inp.j2``):

- ``baseline``: the ballistic parachute, then a gravity turn from 1000 m above the
  surface; targeting of the touchdown conditions (no range to the target);
- ``chute_thrust``: the baseline plus a thrust event right after full inflation; the range
  to the target at touchdown minimized over 15 controls, the event-4 first guesses from
  the handoff geometry (:func:`first_guess`, after the seed's Figure 23);
- ``chute_thrust_plain``: the same deck from fixed first guesses (the heuristic off);
- ``hover``: two decks chained, part 1 a gravity turn to a hover 500 m above the surface
  (the speed null, its altitude targeted; the range to the target minimized), part 2
  from part 1's final state to the target on the thrusters, pointed relative to the
  ground by relative Euler angles (targeted to it; first guesses from the hover's offset,
  :func:`hover_guess`); two rows, ``hover1`` and ``hover2``;
- ``oneturn``: the guided lifting parachute with one bank turn, nulled at an optimized
  time, then the baseline's gravity turn; the range to the target minimized.

How a deck is solved (:func:`solve_deck`): an optimization first targets its end
conditions alone from the first guess (a feasible start, as POST users did by hand), then
optimizes from there; a targeting deck is targeted. Each stage runs the deck's method
(``srchm`` 4, projected gradient) and, when that does not converge, SQP (``srchm`` 5): a
targeting from the same start, an optimization from the method's answer, followed by the
deck's method again from SQP's answer (:func:`_search`); an optimization that converged
only because no step improved it (``stalled``) is polished the same way, and the best
converged answer kept (:func:`best_answer`); a targeting that SQP did not solve from
the first guess is tried by SQP from the method's end too. A deck whose search did not
converge is solved again from a second guess (:func:`second_guess`: the gravity turn
braking at one rate, :func:`gravity_turn_guess`; the hover's part 2: the closest of a
family of guesses, :func:`hover_candidates`, :func:`closest_guess`) and the better
answer kept (:func:`better`); every trajectory flown counts in ``flights``.
:func:`hover_reach` bounds how far the hover's propellant can carry it.
:func:`convergence` counts the converged states and, apart, those within
:data:`MISS_GOAL_M` of the target.

Everything here returns data; nothing prints or writes files.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from mplcli.deck import parse_text
from mplcli.deck.model import Deck
from mplcli.deck.render import render_text
from mplcli.engine import FlightProgram, compile_deck, fly
from mplcli.environment.geodesy import tangent_offsets
from mplcli.errors import MplcliError
from mplcli.targeting import SQP, SearchResult, SearchSpec, flight_deck, search, search_spec
from mplcli.targeting.evaluate import Flyer
from mplcli.targeting.problem import Scaled

#: The target (the seed's reference point) and the landing surface.
LONREF = 93.8023
LATREFGD = -15.8384
SURFACE_M = 2500.0
#: The handoff state a scenario deck takes, in the templates' parameter names.
STATE_PARAMS = ("gdalt", "azvelr", "gammar", "gdlat", "long", "velr")


@dataclass(frozen=True)
class Scenario:
    """One scenario of the study: its template(s), how it is labelled and the seed's
    convergence (``seed``: converged, of ``seed_of`` states, per part)."""

    name: str
    label: str
    templates: tuple[str, ...]
    parts: tuple[str, ...]
    seed: tuple[int | None, ...]
    seed_of: int = 235


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("baseline", "Baseline", ("scen_baseline",), ("baseline",), (None,)),
        Scenario(
            "chute_thrust",
            "Thrust on a ballistic parachute (first guesses)",
            ("scen_chute_thrust",),
            ("chute_thrust",),
            (216,),
        ),
        Scenario(
            "chute_thrust_plain",
            "Thrust on a ballistic parachute (no first guesses)",
            ("scen_chute_thrust",),
            ("chute_thrust_plain",),
            (None,),
        ),
        Scenario(
            "hover",
            "Hover and thrust laterally",
            ("scen_hover1", "scen_hover2"),
            ("hover1", "hover2"),
            (234, 180),
        ),
        Scenario(
            "oneturn",
            "Guided lifting parachute, one turn",
            ("scen_oneturn",),
            ("oneturn",),
            (None,),
        ),
    )
}

# ------------------------------------------------------------------ first guesses

#: The baseline's unpowered carry (m): how far along its heading the nominal handoff
#: (decks/mpl.inp's) lands with the chute and the gravity turn (measured: 7.7 km).
CARRY_M = 7700.0
#: Range offset (m) at which the on-chute thrust guess saturates.
AIM_SCALE_M = 1500.0
#: Largest pitch and yaw (deg) of the on-chute guess; throttle range of the guess.
AIM_ANGLE_DEG = 60.0
AIM_THROTTLE = (0.05, 0.3)


@dataclass(frozen=True)
class Geometry:
    """The handoff geometry of Figure 23: where the lander would land unpowered relative
    to the target, along its heading (``along_m``, positive: the target lies ahead of the
    predicted landing point) and across it (``cross_m``, positive: to the right)."""

    along_m: float
    cross_m: float
    bearing_deg: float  # from the handoff point to the target, from north toward east
    heading_deg: float

    @property
    def offset_m(self) -> float:
        return math.hypot(self.along_m, self.cross_m)


def geometry(
    state: Mapping[str, float],
    lonref: float = LONREF,
    latrefgd: float = LATREFGD,
    carry_m: float = CARRY_M,
) -> Geometry:
    """The target seen from the handoff state's predicted unpowered landing point."""
    north, east = tangent_offsets(
        latrefgd, lonref, float(state["gdlat"]), float(state["long"]), SURFACE_M
    )
    n, e = float(north), float(east)
    heading = math.radians(float(state["azvelr"]))
    along = n * math.cos(heading) + e * math.sin(heading)
    cross = -n * math.sin(heading) + e * math.cos(heading)
    bearing = math.degrees(math.atan2(e, n)) % 360.0
    return Geometry(along - carry_m, cross, bearing, float(state["azvelr"]) % 360.0)


def first_guess(geo: Geometry) -> dict[str, float]:
    """Event-4 first guesses of the thrust on the parachute from the handoff geometry.

    Pitch and yaw point the thrust's horizontal part at the target from the predicted
    landing point: a target short of it (``along < 0``, the usual overshoot to the east)
    pitches up (``alpha > 0``: the flown sign that moves the landing back), one ahead
    pitches down; a target to the right yaws right (``beta > 0``). Each angle grows with
    its offset and saturates at :data:`AIM_ANGLE_DEG` beyond :data:`AIM_SCALE_M`; the
    throttle grows with the whole offset within :data:`AIM_THROTTLE`. Rates start at 0.
    """
    clip = lambda v: max(-1.0, min(1.0, v / AIM_SCALE_M))  # noqa: E731
    lo, hi = AIM_THROTTLE
    eta = lo + (hi - lo) * min(1.0, geo.offset_m / (2.0 * AIM_SCALE_M))
    return {
        "eta4": round(eta, 6),
        "pit4": round(-AIM_ANGLE_DEG * clip(geo.along_m), 6),
        "pitr4": 0.0,
        "yaw4": round(AIM_ANGLE_DEG * clip(geo.cross_m), 6),
        "yawr4": 0.0,
    }


def oneturn_guess(geo: Geometry) -> dict[str, float]:
    """The one turn's first guesses: bank toward the target's side (30 deg), fire-wire
    20 s after full inflation, the turn held 20 s."""
    return {"t1": 20.0, "bank": math.copysign(30.0, geo.cross_m), "turn": 20.0}


#: The hover deck's thrust tilt (deg) toward the target, the planet's ``go`` (m/s^2),
#: engine 1's specific impulse (s; the weight flow is thrust / ispv), vacuum thrust and
#: back-pressure loss near the surface (N), and the hover's height above the surface and
#: event 3's (m): what :func:`hover_guess` uses.
HOVER_TILT_DEG = 30.0
GO = 3.718
ISPV_S = 553.9
THRUST_N = 2800.0
BACK_PRESSURE_N = 120.0
HOVER_HEIGHT_M = 500.0
HOVER_EVENT3_M = 250.0


def hover_guess(hover: Mapping[str, float], tilt_deg: float = HOVER_TILT_DEG) -> dict[str, float]:
    """First guesses of the hover deck's part 2 (``scen_hover2``) from the hover state.

    Three phases, one per event of the deck. Until ``t2`` the thrust tilts ``tilt_deg``
    (default :data:`HOVER_TILT_DEG`) toward the target (pitch: the tilt toward the south; roll -
    180: toward the east) and its vertical part holds the descent rate; at a tilt
    ``theta`` the lateral acceleration is then ``go tan theta``, so that a move of ``L``
    takes ``2 t2`` with ``t2 = sqrt(L / (go tan theta))``. From ``t2`` it tilts as far
    away to brake for as long, while the lander drops the 250 m to event 3; from there
    the thrust stands up and brakes the descent to 2 m/s at the surface. The throttles
    carry each phase's mean weight as the propellant burns. Rough by design: the
    targeting does the rest.
    """
    north, east = tangent_offsets(
        LATREFGD, LONREF, float(hover["gdlat"]), float(hover["long"]), SURFACE_M
    )
    n, e = float(north), float(east)
    dist = math.hypot(n, e)
    tilt = math.radians(tilt_deg)
    t2 = min(max(math.sqrt(dist / (GO * math.tan(tilt))), 2.0), 60.0)
    v0 = max(-float(hover["velr"]) * math.sin(math.radians(float(hover["gammar"]))), 0.0)
    drop = HOVER_HEIGHT_M - HOVER_EVENT3_M
    # phase 2's net downward acceleration and phase 3's net upward one, within 0.3 go
    # either way (a short move leaves the drop to event 3 after t2)
    down = min(max(2.0 * (drop - v0 * t2) / t2**2, -0.3 * GO), 0.3 * GO)
    v3 = max(v0 + down * t2, 0.0)
    brake = min(max((v3 * v3 - 4.0) / (2.0 * HOVER_EVENT3_M), -0.3 * GO), 0.3 * GO)
    weight = float(hover["wgtsg"])

    def throttle(accel_up: float, cos_tilt: float, seconds: float) -> tuple[float, float]:
        """The throttle of a phase and the weight at its end."""
        nonlocal weight
        flow = weight * (1.0 + accel_up / GO) / (cos_tilt * ISPV_S)
        mean = weight - 0.5 * seconds * flow
        weight -= seconds * flow
        eta = (mean * (1.0 + accel_up / GO) / cos_tilt + BACK_PRESSURE_N) / THRUST_N
        return round(min(max(eta, 0.05), 1.5), 6), weight

    eta1, _ = throttle(0.0, math.cos(tilt), t2)
    eta2, _ = throttle(-down, math.cos(tilt), t2)
    mean_speed = max(0.5 * (v3 + 2.0), 1.0)
    eta3, _ = throttle(brake, 1.0, HOVER_EVENT3_M / mean_speed)
    un, ue = (n / dist, e / dist) if dist > 0.0 else (0.0, 0.0)
    south, eastward = -un * tilt_deg, ue * tilt_deg
    return {
        "eta1": eta1,
        "pit1": round(south, 6),
        "rol1": round(180.0 + eastward, 6),
        "t2": round(t2, 6),
        "eta2": eta2,
        "pit2": round(-south, 6),
        "rol2": round(180.0 - eastward, 6),
        "eta3": eta3,
        "pit3": 0.0,
        "rol3": 180.0,
    }


#: The gravity turn's engine: its weight after the chute is jettisoned (N), the speed
#: and height of the touchdown it aims at (m/s, m above the surface).
JETTISON_N = 276.702
TURN_WEIGHT_N = 1937.297 - JETTISON_N
TOUCHDOWN_MPS = 2.0


def gravity_turn_guess(
    at_start: Mapping[str, float], start_m: float, second_m: float, weight_n: float = TURN_WEIGHT_N
) -> dict[str, float]:
    """Throttles of a gravity turn that brakes at one constant rate from where it starts
    (``at_start``: the flown state at its first event, ``start_m`` above the surface) to
    :data:`TOUCHDOWN_MPS` at the surface, its second setting ``second_m`` above it.

    Along the turn the thrust opposes the velocity; its vertical part carries the weight
    and brakes the descent rate ``w`` at ``a = (w^2 - 2^2) / (2 h)``, so the thrust is
    ``m (go + a) / sin(gamma)`` plus the nozzle's back-pressure loss, ``m`` the mass then
    (the second setting's after the propellant the first burned). The angles are 0: the
    pure gravity turn. The fastest brake to the surface burns least: a guess that brakes
    early hovers down the rest and can empty the tank (the baseline's dry touchdowns).
    """
    speed = max(float(at_start["velr"]), 1.0)
    sin_gamma = max(math.sin(-math.radians(float(at_start["gammar"]))), 0.3)
    w = speed * sin_gamma
    a = max((w * w - TOUCHDOWN_MPS**2) / (2.0 * start_m), 0.0)
    mass = weight_n / GO

    def eta(m: float) -> float:
        thrust = m * (GO + a) / sin_gamma + BACK_PRESSURE_N
        return round(min(max(thrust / THRUST_N, 0.05), 1.6), 6)

    eta4 = eta(mass)
    w5 = math.sqrt(max(w * w - 2.0 * a * (start_m - second_m), TOUCHDOWN_MPS**2))
    seconds = (w - w5) / a if a > 0.0 else 0.0
    burned = eta4 * THRUST_N * seconds / ISPV_S / GO
    eta5 = eta(mass - burned)
    return {"eta4": eta4, "alp4": 0.0, "bet4": 0.0, "eta5": eta5, "alp5": 0.0, "bet5": 0.0}


@dataclass(frozen=True)
class Reach:
    """How far the hover's part 2 can move on its propellant, from the rocket equation
    alone (no optimizer): ``dv_mps`` the speed its propellant buys, ``holding_m`` the
    reach of a move that holds the weight up all the way (``dv^2 / (8 go)``) and
    ``bound_m`` the reach of any profile that ends at the surface as slowly as it
    started (``dv^2 / (4 go)``); see docs/guide/scenarios.md."""

    dv_mps: float
    holding_m: float
    bound_m: float


def hover_reach(weight_n: float, propellant_n: float, kept_n: float = 1.0) -> Reach:
    """:class:`Reach` of a hover of weight ``weight_n`` with ``propellant_n`` left, of
    which ``kept_n`` must remain at touchdown (the decks' 1 N).

    With the weight flow thrust / ``ispv`` (weights in Mars newtons, ``go``), the
    propellant buys ``dv = ispv go ln(W / (W - P + kept))``. A move of ``L`` in ``T``
    seconds owes the vertical impulse ``go T`` (the descent starts and ends within a
    couple of metres per second) and, holding the weight, the lateral ``4 L / T``
    (accelerate to twice the mean speed and back): least ``sqrt(8 go L)``. Any profile
    owes at least their vector sum ``sqrt((go T)^2 + (2 L / T)^2)``, least
    ``2 sqrt(go L)``. Aerodynamic drag is left out (it brakes a lateral move a little,
    and costs as much on the way out).
    """
    usable = max(propellant_n - kept_n, 0.0)
    dv = ISPV_S * GO * math.log(weight_n / max(weight_n - usable, 1e-9))
    return Reach(dv, dv * dv / (8.0 * GO), dv * dv / (4.0 * GO))


#: The family of part-2 first guesses a restart picks from (:func:`hover_candidates`):
#: the thrust's tilt (deg), factors on phase 1's throttle (above 1 the lander climbs as
#: it accelerates toward the target and falls as it brakes, a hop, which reaches farther
#: on the same propellant than holding the weight up all the way: see :func:`hover_reach`),
#: on ``t2`` and on phase 2's throttle.
HOVER_SCAN = ((30.0, 45.0, 60.0), (1.0, 1.2, 1.4), (0.7, 1.0), (0.8, 1.0))


def hover_candidates(hover: Mapping[str, float]) -> list[dict[str, float]]:
    """Part 2's first guesses over :data:`HOVER_SCAN`, from :func:`hover_guess`."""
    out = []
    for tilt, boost, timing, brake in itertools.product(*HOVER_SCAN):
        g = hover_guess(hover, tilt)
        g.update(
            eta1=round(min(g["eta1"] * boost, 1.6), 6),
            t2=round(max(g["t2"] * timing, 0.5), 6),
            eta2=round(min(g["eta2"] * brake, 1.6), 6),
        )
        out.append(g)
    return out


def closest_guess(deck: Deck, candidates: Sequence[Mapping[str, float]]) -> int:
    """Of ``candidates`` (values of ``deck``'s independent variables, in the order of its
    ``$search`` block), the index of the one whose trajectory lies least outside the end
    conditions (the summed violations beyond the tolerances, in tolerances): all flown as
    one batch, no search."""
    spec = search_spec(deck)
    if spec is None:
        raise MplcliError(f"{deck.path}: the deck has no search")
    flyer = Flyer(compile_deck(flight_deck(deck)), spec)
    lower = np.array([u.lower for u in spec.independents])
    upper = np.array([u.upper for u in spec.independents])
    points = np.clip(np.array([list(c.values()) for c in candidates], dtype=float), lower, upper)
    ev = flyer.fly(points)
    s = Scaled.of(spec, ev.row(0))
    merit = np.maximum(s.violation(s.c(ev)) - 1.0, 0.0).sum(axis=1)
    return int(np.argmin(np.where(ev.ok & np.isfinite(merit), merit, np.inf)))


# ------------------------------------------------------------------ decks


def state_params(state: Mapping[str, float]) -> dict[str, float]:
    """The template parameters of a handoff state."""
    try:
        return {k: float(state[k]) for k in STATE_PARAMS}
    except KeyError as exc:
        raise MplcliError(
            f"a scenario state needs {', '.join(STATE_PARAMS)}; missing {exc.args[0]!r}"
        ) from None


def scenario_params(name: str, state: Mapping[str, float]) -> dict[str, float]:
    """Template parameters of scenario ``name``'s first deck for ``state`` (the handoff
    state plus the first guesses the scenario computes)."""
    if name not in SCENARIOS:
        raise MplcliError(f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)}")
    params = state_params(state)
    if name == "chute_thrust":
        params.update(first_guess(geometry(state)))
    elif name == "oneturn":
        params.update(oneturn_guess(geometry(state)))
    return params


def render_scenario(template: str, params: Mapping[str, Any], title: str = "") -> Deck:
    """Render and parse one scenario deck (a deck error means a broken template)."""
    values = dict(params)
    if title:
        values["title"] = title
    return parse_text(render_text(template, values), f"{title or template}.inp")


# ------------------------------------------------------------------ solving


@dataclass(frozen=True)
class Solved:
    """A solved deck: the result, its program, the flights of every stage and the
    solution flown (``final``: its last state)."""

    result: SearchResult
    program: FlightProgram
    flights: int
    iterations: int
    stage: str
    final: Mapping[str, float]
    status: str
    initial_wprop: float


def _with_guesses(spec: SearchSpec, values: tuple[float, ...]) -> SearchSpec:
    return replace(
        spec,
        independents=tuple(
            replace(u, guess=float(min(max(v, u.lower), u.upper)))
            for u, v in zip(spec.independents, values, strict=True)
        ),
    )


def _search(program: FlightProgram, spec: SearchSpec) -> list[tuple[str, SearchResult]]:
    """The deck's method, then SQP if it did not converge: a targeting from the same start
    (the method's end is where it failed), an optimization from the method's answer (the
    best point it found within the end conditions), and then the deck's method once more
    from SQP's answer, which need not meet the end conditions. An optimization that
    converged only because no step improved it (``stalled``) is polished the same way."""
    out = [(spec.method_name, search(program, spec))]
    done = out[0][1].converged and not (spec.cost is not None and out[0][1].stalled)
    if done or spec.method == SQP:
        return out
    sqp = replace(spec, method=SQP)
    if spec.cost is None:
        out.append((sqp.method_name, search(program, sqp)))
        if out[-1][1].converged or out[0][1].values == tuple(u.guess for u in spec.independents):
            return out
        # a targeting that stalled at the edge of a tolerance (the baseline's ur a few
        # millimetres per second short of its band) is often closer to a solution than
        # its start: SQP from there too
        near = _with_guesses(sqp, out[0][1].values)
        return out + [(f"{sqp.method_name} (from the {spec.method_name}'s answer)",
                       search(program, near))]  # fmt: skip
    first = out[0][1].iterations[0].cost if out[0][1].iterations else None
    if first is not None and math.isfinite(first):  # one scale for the whole chain
        spec = replace(spec, cost_scale=max(abs(first), 1.0))
        sqp = replace(sqp, cost_scale=spec.cost_scale)
    sqp = _with_guesses(sqp, out[0][1].values)
    out.append((f"{sqp.method_name} (from the {spec.method_name}'s answer)",
                search(program, sqp)))  # fmt: skip
    if out[-1][1].converged and not out[-1][1].stalled:
        return out
    again = _with_guesses(spec, out[-1][1].values)
    return out + [(f"{spec.method_name} (after SQP)", search(program, again))]


def solve_deck(deck: Deck) -> Solved:
    """Solve a scenario deck's search (see the module docstring) and fly the answer."""
    spec = search_spec(deck)
    if spec is None:
        raise MplcliError(f"{deck.path}: the scenario deck has no search (srchm = 0)")
    program = compile_deck(flight_deck(deck))
    tried: list[tuple[str, SearchResult]] = []
    start = spec
    if spec.cost is not None and spec.conditions:
        targeting = [(f"targeting, {m}", r) for m, r in _search(program, replace(spec, cost=None))]
        tried += targeting
        ok = [r for _, r in targeting if r.converged]
        if ok:
            start = _with_guesses(spec, ok[0].values)
    tried += _search(program, start)
    flights = sum(r.flights for _, r in tried)
    iterations = sum(max(len(r.iterations) - 1, 0) for _, r in tried)
    final = [(m, r) for m, r in tried if r.spec.cost is not None or spec.cost is None]
    stage, result = best_answer(final)
    trajectory = fly(program, result.solution)
    wprop0 = float(program.values[program.column_of((deck.events[0].number, "wpropi", None))])
    return Solved(
        result,
        program,
        flights,
        iterations,
        stage,
        dict(trajectory.final),
        trajectory.status,
        wprop0,
    )


def best_answer(tried: list[tuple[str, SearchResult]]) -> tuple[str, SearchResult]:
    """Of the stages that solved one problem, the answer: a converged one first, then one
    within the end conditions, then the lowest cost."""
    converged = [(m, r) for m, r in tried if r.converged]
    return min(converged or tried, key=lambda mr: _rank(mr[1]))


def _rank(result: SearchResult) -> tuple[float, float]:
    ratio = [
        abs(e) / c.tolerance for e, c in zip(result.errors, result.spec.conditions, strict=True)
    ]
    worst = max(ratio, default=0.0)
    worst = worst if math.isfinite(worst) else math.inf
    cost = result.cost if result.cost is not None and math.isfinite(result.cost) else math.inf
    return (max(worst, 1.0), -result.spec.cost.sense * cost if result.spec.cost else 0.0)


def _row(
    scenario: str, part: str, solved: Solved, seconds: float, state: Mapping[str, float]
) -> dict[str, Any]:
    f = solved.final
    north, east = tangent_offsets(float(f["gdlat"]), float(f["long"]), LATREFGD, LONREF, SURFACE_M)
    r = solved.result
    return {
        "scenario": scenario,
        "part": part,
        "converged": bool(r.converged),
        "outcome": r.outcome,
        "stage": solved.stage,
        "iterations": int(solved.iterations),
        "flights": int(solved.flights),
        "cost": float(r.cost) if r.cost is not None else float("nan"),
        "miss_m": float(math.hypot(float(north), float(east))),
        "north_m": float(north),
        "east_m": float(east),
        "initial_long": float(state["long"]),
        "initial_gdlat": float(state["gdlat"]),
        "final_long": float(f["long"]),
        "final_gdlat": float(f["gdlat"]),
        "final_gdalt": float(f["gdalt"]),
        "ur": float(f["ur"]),
        "vr": float(f["vr"]),
        "wr": float(f["wr"]),
        "propellant_used_n": float(solved.initial_wprop - float(f["wprop"])),
        "propellant_left_n": float(f["wprop"]),
        "flight_status": solved.status,
        "wall_s": float(seconds),
    }


def _skipped(scenario: str, part: str, why: str) -> dict[str, Any]:
    nan = float("nan")
    row: dict[str, Any] = dict.fromkeys(
        (
            "cost",
            "miss_m",
            "north_m",
            "east_m",
            "initial_long",
            "initial_gdlat",
            "final_long",
            "final_gdlat",
            "final_gdalt",
            "ur",
            "vr",
            "wr",
            "propellant_used_n",
            "propellant_left_n",
            "wall_s",
        ),
        nan,
    )
    row.update(
        scenario=scenario,
        part=part,
        converged=False,
        outcome="not run",
        stage=why,
        iterations=0,
        flights=0,
        flight_status="",
    )
    return row


#: Per scenario deck with a gravity turn: the event at which it starts (1000 m above the
#: surface) and the template names of its two settings (throttle, pitch and yaw there and
#: 500 m above the surface), in :func:`gravity_turn_guess`'s order.
TURNS: dict[str, tuple[float, tuple[str, ...]]] = {
    "baseline": (4.0, ("eta4", "alp4", "bet4", "eta5", "alp5", "bet5")),
    "chute_thrust": (5.0, ("eta5", "pit5", "yaw5", "eta6", "pit6", "yaw6")),
    "chute_thrust_plain": (5.0, ("eta5", "pit5", "yaw5", "eta6", "pit6", "yaw6")),
    "oneturn": (250.0, ("eta4", "alp4", "bet4", "eta5", "alp5", "bet5")),
}


def second_guess(name: str, params: Mapping[str, float], deck: Deck) -> dict[str, float] | None:
    """Scenario ``name``'s second set of first guesses, for a restart when the search from
    ``params`` (rendered as ``deck``) did not converge: the same, with the gravity turn's
    settings from :func:`gravity_turn_guess` at the state the first guess flies into the
    turn with (the events before it do not depend on the turn's controls). ``None`` for
    a deck without a gravity turn or a first guess that does not reach it."""
    turn = TURNS.get(name)
    if turn is None:
        return None
    event, names = turn
    at = fly(compile_deck(flight_deck(deck)), record=False).state_at(event)
    if at is None:
        return None
    weight = float(at["weight"])  # before the chute is jettisoned, or after
    weight = weight - JETTISON_N if weight > TURN_WEIGHT_N + 1.0 else weight
    guess = gravity_turn_guess(at, 1000.0, 500.0, weight)
    return {**params, **dict(zip(names, guess.values(), strict=True))}


def better(first: Solved, second: Solved) -> Solved:
    """Of a solve and its restart from a second guess, the answer (:func:`best_answer`'s
    ranking), with the flights and iterations of both."""
    stage, best = best_answer([(first.stage, first.result), (second.stage, second.result)])
    chosen = first if best is first.result else replace(second, stage=f"second guess: {stage}")
    return replace(
        chosen,
        flights=first.flights + second.flights,
        iterations=first.iterations + second.iterations,
    )


def run_scenario(name: str, state: Mapping[str, float]) -> list[dict[str, Any]]:
    """Fly scenario ``name`` from handoff ``state``: one row per part (see :func:`_row`).

    The hover's part 2 starts from part 1's solved final state (its weight and
    propellant); it is not run when part 1 did not converge.
    """
    scen = SCENARIOS.get(name)
    if scen is None:
        raise MplcliError(f"unknown scenario {name!r}; expected one of {', '.join(SCENARIOS)}")
    t0 = time.perf_counter()
    params = scenario_params(name, state)
    deck = render_scenario(scen.templates[0], params, scen.parts[0])
    solved = solve_deck(deck)
    if not solved.result.converged:
        again = second_guess(name, params, deck)
        if again is not None:
            retry = solve_deck(render_scenario(scen.templates[0], again, scen.parts[0]))
            solved = better(solved, retry)
    rows = [_row(name, scen.parts[0], solved, time.perf_counter() - t0, state)]
    if name != "hover":
        return rows
    if not solved.result.converged:
        return rows + [_skipped(name, scen.parts[1], "part 1 did not converge")]
    t1 = time.perf_counter()
    f = solved.final
    params = {k: float(f[k]) for k in STATE_PARAMS}  # part 2's own parameters
    params.update(wgtsg=float(f["weight"]), wpropi=float(f["wprop"]), time=float(f["time"]))
    first = hover_guess(params)
    part2 = solve_deck(render_scenario(scen.templates[1], {**params, **first}, scen.parts[1]))
    if not part2.result.converged:
        candidates = [c for c in hover_candidates(params) if c != first]
        deck2 = render_scenario(scen.templates[1], {**params, **first}, scen.parts[1])
        pick = candidates[closest_guess(deck2, candidates)]
        retry = solve_deck(render_scenario(scen.templates[1], {**params, **pick}, scen.parts[1]))
        part2 = better(part2, retry)
    return rows + [_row(name, scen.parts[1], part2, time.perf_counter() - t1, state)]


#: The seed's goal for a precision landing: "within 100 meters of a specified location".
MISS_GOAL_M = 100.0


def convergence(rows: Iterable[Mapping[Any, Any]], within_m: float = MISS_GOAL_M) -> dict:
    """Per part of the study's rows (:func:`run_scenario`'s): the states it was run on
    (the hover's part 2 only where part 1 converged), how many converged (POST's test,
    which an optimization meets wherever no step improves it), and how many of those
    ended within ``within_m`` of the target (of the touchdown; of the hover point for
    part 1). The two counts differ where the range to the target is minimized under end
    conditions and a converged answer is a local one, or the propellant runs short."""
    out: dict[str, dict[str, Any]] = {}
    for r in rows:
        if r["outcome"] == "not run":
            continue
        p = out.setdefault(str(r["part"]), {"states": 0, "converged": 0, "within": 0})
        p["states"] += 1
        if r["converged"]:
            p["converged"] += 1
            p["within"] += int(float(r["miss_m"]) <= within_m)
    for p in out.values():
        p["within_m"] = within_m
    return out


# ------------------------------------------------------------------ PSO on the same problem


@dataclass(frozen=True)
class PsoCheck:
    """A PSO run of a deck's search problem: its best point, cost, feasibility, flights."""

    values: tuple[float, ...]
    cost: float | None
    feasible: bool
    worst_violation: float  # in units of the tolerances (<= 1: within them)
    flights: int


#: PSO's cost of a trajectory that does not fly (above any flown one's penalized cost).
FAILED_COST = 1e15


def pso_check(
    deck: Deck, particles: int = 40, epochs: int = 150, seed: int = 0, penalty: float = 1e3
) -> PsoCheck:
    """Solve a deck's search problem with :func:`mplcli.pso.optimize` instead: the same
    independent variables within the same bounds, the scaled cost of the search plus
    ``penalty`` times what the search's own merit penalizes (:meth:`Scaled.excess`: an
    equality's error beyond half its tolerance, a one-sided condition beyond its bound),
    so that both solve one problem rather than PSO spending the tolerances the search
    keeps in hand; a failed trajectory costs :data:`FAILED_COST`. Each epoch's swarm is
    one engine batch. ``feasible`` is judged by the tolerances, as the search's."""
    from mplcli.pso import PSOOptions, optimize

    spec = search_spec(deck)
    if spec is None:
        raise MplcliError(f"{deck.path}: the deck has no search")
    program = compile_deck(flight_deck(deck))
    flyer = Flyer(program, spec)
    x0 = np.array([u.guess for u in spec.independents])
    first = flyer.fly(x0[None, :])
    s = Scaled.of(spec, first) if first.ok[0] else replace(Scaled.of(spec, first), cost_scale=1.0)
    lower = np.array([u.lower for u in spec.independents])
    upper = np.array([u.upper for u in spec.independents])

    def cost(x: np.ndarray) -> np.ndarray:
        ev = flyer.fly(np.asarray(x, dtype=float))
        over = s.excess(s.c(ev)).sum(axis=1)
        value = s.f(ev) + penalty * over
        # a trajectory that does not fly ranks below every one that does, however far
        # outside the conditions that one ends
        return np.where(ev.ok & np.isfinite(value), value, FAILED_COST)

    opts = PSOOptions(
        dims=len(x0),
        particles=particles,
        max_epochs=epochs,
        lower=lower,
        upper=upper,
        max_velocity=0.1 * (upper - lower),
        stall_epochs=40,
        stall_tol=1e-9,
        track=False,
        inertia_end_epoch=max(epochs - 20, 1),
    )
    res = optimize(cost, opts, rng=seed, seed_positions=x0[None, :])
    best = flyer.fly(np.asarray(res.best_position)[None, :])
    worst = float(s.violation(s.c(best))[0].max(initial=0.0)) if best.ok[0] else math.inf
    value = float(best.cost[0]) if spec.cost is not None else None
    return PsoCheck(
        tuple(float(v) for v in res.best_position), value, worst <= 1.0, worst, int(flyer.flights)
    )
