"""The MPL deck's 25 controls: order, units, search bounds, and where each goes in the deck.

One table, :data:`CONTROLS`, is the whole definition. Its order is the seed's cost-function
signature (``t1..t7, b1..b6, br1..br3, aoa1..aoa3, ss1..ss3, thr1..thr3``), which is also
the order of the neural trajectory generator's outputs. Each control names the deck event
and input it sets (``value`` is the event's criterion value: every time control is a
``tdurp`` criterion, i.e. seconds since the previous event fired) and carries the physical
argument for its bounds. Numbers used in the arguments come from the MPL deck
(``decks/mpl.inp``): parafoil 132.73 m^2 with cd = cl = 0.41 (L/D 1) carrying 1937.3 N
(521 kg); after the jettison a 1660.6 N (446.6 kg) lander with 372 N (100 kg) of propellant
and one 2800 N engine (exit area 0.2 m^2, Isp 553.9 s in deck units, i.e. an exhaust
speed of 2059 m/s and 1.36 kg/s at full throttle); Mars ``go`` = 3.718 m/s^2.

A control vector maps to

- template parameters of ``templates/mpl.inp.j2`` (:func:`template_params`), so the best
  particle becomes a deck ``mplcli run`` can fly (:func:`render_state_deck`);
- per-trajectory overrides of a compiled MPL program (:func:`deck_targets`, applied by
  :func:`mplcli.mission.program.apply_controls`), so a whole swarm flies as one engine batch.

The table is the only source of where each control goes. The template writes each control
into its deck input by hand, so :func:`check_template` proves the two agree: run once per
process before the template is first rendered, it renders the template with a distinct
value for every control and state input, compiles it, and requires each value in exactly
the program column the table names.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mplcli.deck import parse_text
from mplcli.deck.render import render_deck, render_text
from mplcli.engine import compile_deck
from mplcli.engine.program import Key, format_key
from mplcli.environment.terrain.spec import parse_terrain
from mplcli.errors import MplcliError
from mplcli.pipeline.columns import TEMPLATE_SPHERICAL

#: The deck's ``npc(2)`` codes a rendered MPL deck may carry: 1, fixed-step RK4 at ``dt``;
#: 2-5, Dormand-Prince 5(4) at relative tolerance 1e-9 ... 1e-6 per step.
INTEGRATOR_CODES = (1, 2, 3, 4, 5)

#: The bundled MPL deck template (``templates/mpl.inp.j2``).
TEMPLATE = "mpl"
#: The handoff-state columns the deck template takes, in its order.
STATE_PARAMS: tuple[str, ...] = TEMPLATE_SPHERICAL
#: The target the seed's deck aims at (deg, deg, m).
DEFAULT_TARGET: dict[str, float] = {"lonref": 93.8023, "latrefgd": -15.8384, "altref": 2500.0}


@dataclass(frozen=True)
class Control:
    """One dimension of the control vector.

    ``event`` and ``variable`` say what it sets in the deck: ``variable`` is ``"value"``
    (the event's ``tdurp`` criterion) or an input such as ``"bnkpc(1)"``.
    """

    name: str
    unit: str
    lower: float
    upper: float
    event: int
    variable: str
    meaning: str
    argument: str

    @property
    def deck_name(self) -> str:
        """The input's name without its index (``bnkpc`` for ``bnkpc(1)``)."""
        return self.variable.split("(")[0]

    @property
    def deck_index(self) -> int | None:
        """The 1-based array index (``1`` for ``bnkpc(1)``), None for a scalar."""
        if "(" not in self.variable:
            return None
        return int(self.variable.split("(")[1].rstrip(")"))


_GLIDE = (
    "glide time (a search range, neither physics nor hardware): wings level on the L/D-1 "
    "parafoil the lander flies at ~66 m/s down a 43 deg path (q = W / (S sqrt(cd^2 + cl^2)) "
    "= 25 Pa), sinking at ~45 m/s; from the 10-17 km handoffs the glide after an immediate "
    "firewire lasts 162-309 s (measured on the 82 hull states); the three segments split it"
)
_PARAFOIL_BANK = (
    "physics: the payload hangs below the canopy, so the lift (along the suspension lines) "
    "cannot point below the horizon: |bank| <= 90 deg. In this 3-DOF model a point mass "
    "cannot spiral-dive: a steady banked glide at L/D 1 has tan(path) = 1 / cos(bank) "
    "(mplcli/mission/geometry.py, banked_glide); at 60 deg: path 63.4 deg, "
    "load factor 1.26, sink 1.42x the wings-level sink, turn rate ~5 deg/s at 74 m/s; at "
    "90 deg: a vertical descent, load factor 1.41 (never more). Hardware box: |bank| <= 60 "
    "deg, an assumed steering authority of the canopy (the seed's cost checks bnk_max but "
    "gives no value)"
)
_BANK_RATE = (
    "a shape, not a limit: the model has no roll dynamics, bank changes at the events are "
    "steps; the rate only ramps the bank within a segment. 1 deg/s sweeps +-90 deg in 180 s, "
    "longer than most segments; a faster ramp mostly leaves the bank limit, which the cost "
    "rejects. The MPL deck leaves bnkpc(2) set in the thrust events, so br3 keeps turning the "
    "thrust about the velocity after the jettison"
)
_THRUST_TILT = (
    "physics: the thrust must not push the lander toward the ground (below the horizon it "
    "adds to gravity), a tilt limit of 90 deg from the local vertical. With pi1t = -90 the "
    "thrust is +z_b = (sin a cos b, -sin a sin b, cos a) in wind axes; at zero bank and "
    "sideslip its tilt from vertical is |aoa + 180 + gamma| on an air-relative path angle "
    "gamma (mplcli/mission/geometry.py, checked against the engine's flown thrust to 0.01 "
    "deg): on the -43 deg path after the jettison aoa = -90 is 47 deg from vertical, aoa = "
    "-137 straight up, aoa = -47 horizontal. The box holding every tilt <= 90 deg on paths "
    "from -90 to -30 deg is aoa in [-180, 0] (the whole retro half-space), sideslip +-90. "
    "Hardware box: tilt <= 52 deg = acos(W / T) with W = 1660.6 N and T = 2690 N (T/W 1.62: "
    "the vertical thrust still holds the weight), an attitude-envelope assumption: aoa in "
    "[-180, -38], sideslip +-52"
)
_THRUST_BANK = (
    "in the thrust phase the bank only turns the thrust about the air-relative velocity; "
    "the aoa/sideslip box already spans the retro half-space at zero bank, so +-90 deg adds "
    "every rotation of a tilt without repeating one (the cost's thrust-phase limit is +-180)"
)
_THROTTLE = (
    "physics: etapc is the fraction of the 2800 N vacuum thrust (thrust = eta 2800 N - 0.2 "
    "m^2 x ambient pressure): 0 is off, 1 full; hovering the 1660 N lander takes ~0.63"
)
_THRUST_TIME = (
    "physics: 372 N of propellant lasts 74 s at full throttle and 116 s at the hover "
    "throttle (0.63), so a thrust event more than 120 s after the previous one is never "
    "reached with propellant left; the last segment runs until touchdown"
)
_T1 = (
    "physics: in this model the parafoil's cd and cl do not depend on Mach or q, and the "
    "seed's own validation problem fires the wire at once (tdurp = 0): t1 >= 0. The chute "
    "reaches the 3500 m jettison altitude 72-147 s after full inflation (hull states): a "
    "firewire after that leaves no jettison (the run crashes), so t1 <= 150. Hardware box: "
    "a ram-air parafoil is deployed subsonic; the slowest hull state falls below Mach 0.8 "
    "15.6 s after full inflation (Mach 1.4-2.3 and 330-580 Pa at inflation), so t1 >= 16"
)
_T5 = (
    "physics: the model has nothing for the lander to collide with, so t5 >= 0 (hardware "
    "box: 0.5 s for the parafoil to clear the lander). The lander leaves the parafoil at "
    "~66 m/s (sink ~45 m/s) and falls at up to 3.7 m/s^2, while full thrust brakes it at "
    "only (2690 - 1660) N / 447 kg = 2.3 m/s^2: from the slowest jettison an engine started "
    "later than ~4 s can no longer stop the fall within 1000 m; 5 s bounds that"
)

_ControlRow = tuple[str, str, float, float, int, str, str, str]


def _rows(spec: tuple[_ControlRow, ...]) -> tuple[Control, ...]:
    return tuple(Control(*row) for row in spec)


CONTROLS: tuple[Control, ...] = _rows((
    ("t1", "s", 0.0, 150.0, 25, "value", "firewire: time after full chute inflation "
     "(event 22) when the chute becomes a parafoil (event 25)", _T1),
    ("t2", "s", 0.0, 40.0, 30, "value", "first steering event, after the firewire",
     _GLIDE + "; the first turn comes within 40 s: a later first turn is the same schedule "
     "with b1 = 0 and t3, t4 taking the rest (one segment fewer)"),
    ("t3", "s", 0.0, 150.0, 35, "value", "second steering event, after the first",
     _GLIDE + " (skipped if the jettison comes first)"),
    ("t4", "s", 0.0, 150.0, 40, "value", "third steering event, after the second",
     _GLIDE + " (skipped if the jettison comes first)"),
    ("t5", "s", 0.0, 5.0, 255, "value", "engine start, after the jettison at 1000 m "
     "above the surface (event 250)", _T5),
    ("t6", "s", 0.0, 120.0, 260, "value", "second thrust event, after the first", _THRUST_TIME),
    ("t7", "s", 0.0, 120.0, 265, "value", "third thrust event, after the second", _THRUST_TIME),
    ("b1", "deg", -90.0, 90.0, 30, "bnkpc(1)", "bank of steering event 1", _PARAFOIL_BANK),
    ("b2", "deg", -90.0, 90.0, 35, "bnkpc(1)", "bank of steering event 2", _PARAFOIL_BANK),
    ("b3", "deg", -90.0, 90.0, 40, "bnkpc(1)", "bank of steering event 3", _PARAFOIL_BANK),
    ("b4", "deg", -90.0, 90.0, 255, "bnkpc(1)", "bank of thrust event 1", _THRUST_BANK),
    ("b5", "deg", -90.0, 90.0, 260, "bnkpc(1)", "bank of thrust event 2", _THRUST_BANK),
    ("b6", "deg", -90.0, 90.0, 265, "bnkpc(1)", "bank of thrust event 3", _THRUST_BANK),
    ("br1", "deg/s", -1.0, 1.0, 30, "bnkpc(2)", "bank rate of steering event 1", _BANK_RATE),
    ("br2", "deg/s", -1.0, 1.0, 35, "bnkpc(2)", "bank rate of steering event 2", _BANK_RATE),
    ("br3", "deg/s", -1.0, 1.0, 40, "bnkpc(2)", "bank rate of steering event 3", _BANK_RATE),
    ("aoa1", "deg", -180.0, 0.0, 255, "alppc(1)", "angle of attack, thrust event 1",
     _THRUST_TILT),
    ("aoa2", "deg", -180.0, 0.0, 260, "alppc(1)", "angle of attack, thrust event 2",
     _THRUST_TILT),
    ("aoa3", "deg", -180.0, 0.0, 265, "alppc(1)", "angle of attack, thrust event 3",
     _THRUST_TILT),
    ("ss1", "deg", -90.0, 90.0, 255, "betpc(1)", "sideslip, thrust event 1",
     "sideslip turns the retro thrust toward y_w: at aoa = -90 its tilt from vertical is "
     "acos(cos(ss) |sin(gamma)|), so on a vertical path |ss| equals the tilt. " + _THRUST_TILT),
    ("ss2", "deg", -90.0, 90.0, 260, "betpc(1)", "sideslip, thrust event 2", "as ss1"),
    ("ss3", "deg", -90.0, 90.0, 265, "betpc(1)", "sideslip, thrust event 3", "as ss1"),
    ("thr1", "-", 0.0, 1.0, 255, "etapc(1)", "throttle, thrust event 1", _THROTTLE),
    ("thr2", "-", 0.0, 1.0, 260, "etapc(1)", "throttle, thrust event 2", _THROTTLE),
    ("thr3", "-", 0.0, 1.0, 265, "etapc(1)", "throttle, thrust event 3", _THROTTLE),
))  # fmt: skip

#: The physics box is :data:`CONTROLS`' own bounds. The hardware box adds the limits that
#: are assumptions about the hardware rather than the model's physics (docs/bounds.md):
#: subsonic parafoil deployment (t1), parafoil clearance (t5), the canopy's steering
#: authority (b1-b3), and a thrust tilt within acos(W/T) = 52 deg of vertical (aoa, ss).
HARDWARE_BOUNDS: dict[str, tuple[float, float]] = {
    "t1": (16.0, 150.0),
    "t5": (0.5, 5.0),
    **{f"b{i}": (-60.0, 60.0) for i in (1, 2, 3)},
    **{f"aoa{i}": (-180.0, -38.0) for i in (1, 2, 3)},
    **{f"ss{i}": (-52.0, 52.0) for i in (1, 2, 3)},
}
#: The boxes :func:`control_space` knows: ``physics`` (the default) and ``hardware``.
BOXES: dict[str, dict[str, tuple[float, float]]] = {"physics": {}, "hardware": HARDWARE_BOUNDS}
#: The parafoil-bank limit the cost checks (``[cost] parafoil_bank_limit_deg``) per box.
PARAFOIL_BANK_LIMIT_DEG: dict[str, float] = {"physics": 90.0, "hardware": 60.0}
#: The thrust-tilt limit (deg from the local vertical) each box is argued from.
THRUST_TILT_LIMIT_DEG: dict[str, float] = {"physics": 90.0, "hardware": 52.0}

NAMES: tuple[str, ...] = tuple(c.name for c in CONTROLS)
DIMS = len(CONTROLS)
_INDEX = {name: i for i, name in enumerate(NAMES)}


def control(name: str) -> Control:
    """The control called ``name`` (``KeyError`` if none)."""
    return CONTROLS[_INDEX[name]]


@dataclass(frozen=True)
class ControlSpace:
    """The search box: per-control bounds, the table's unless overridden.

    Build with :func:`control_space`; ``lower`` and ``upper`` are in :data:`NAMES` order.
    """

    lower: tuple[float, ...]
    upper: tuple[float, ...]

    def arrays(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The bounds as two ``(25,)`` arrays."""
        return np.array(self.lower), np.array(self.upper)

    def bound(self, name: str) -> tuple[float, float]:
        """``(lower, upper)`` of one control."""
        i = _INDEX[name]
        return self.lower[i], self.upper[i]


def control_space(
    overrides: Mapping[str, object] | None = None, box: str = "physics"
) -> ControlSpace:
    """The search box ``box`` (``physics``, the table's bounds, or ``hardware``, see
    :data:`HARDWARE_BOUNDS`) with ``overrides`` (``{name: [lower, upper]}``) applied.

    Raises
    ------
    MplcliError
        For an unknown box or control name or a bound pair that is not two finite numbers
        with lower < upper.
    """
    if box not in BOXES:
        raise MplcliError(f"bounds: unknown box {box!r}; the boxes are {', '.join(BOXES)}")
    overrides = {**BOXES[box], **dict(overrides or {})}
    lower = [c.lower for c in CONTROLS]
    upper = [c.upper for c in CONTROLS]
    for name, pair in (overrides or {}).items():
        if name not in _INDEX:
            raise MplcliError(
                f"bounds: unknown control {name!r}; the controls are {', '.join(NAMES)}"
            )
        try:
            lo, hi = (float(v) for v in pair)  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            raise MplcliError(
                f"bounds.{name}: expected [lower, upper] (two numbers), got {pair!r}"
            ) from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise MplcliError(f"bounds.{name}: need finite lower < upper, got [{lo}, {hi}]")
        lower[_INDEX[name]], upper[_INDEX[name]] = lo, hi
    return ControlSpace(tuple(lower), tuple(upper))


def as_vector(x: object) -> NDArray[np.float64]:
    """``x`` as a ``(25,)`` float array (a sequence in :data:`NAMES` order, or a mapping)."""
    if isinstance(x, Mapping):
        missing = [n for n in NAMES if n not in x]
        if missing:
            raise MplcliError(f"control vector: missing {', '.join(missing)}")
        return np.array([float(x[n]) for n in NAMES])
    arr = np.asarray(x, dtype=float)
    if arr.shape != (DIMS,):
        raise MplcliError(f"control vector: expected {DIMS} values, got shape {arr.shape}")
    return arr


def terrain_params(terrain: str | None, altref: float) -> dict[str, object]:
    """The template parameters of the ground the MPL deck lands on (None or blank: none,
    the flat ground at ``altref``, as the deck always assumed).

    ``terrain`` is the deck's ``terrain`` input (:mod:`mplcli.environment.terrain.spec`);
    a file it names is taken relative to the current directory and written with its
    absolute path, so the rendered deck flies from anywhere. A flat terrain also gives
    ``surface``, its height (``'flat'``: ``altref``; ``'flat level=H'``: ``H``): the
    template then writes the jettison and touchdown criteria on ``gdalt`` at the same
    heights above the ground, so ``'flat'`` flies bit for bit as no terrain does. Any
    other terrain's criteria are on ``hagl``.

    Raises
    ------
    MplcliError
        For a malformed terrain input or a missing file (saying what was expected).
    """
    if terrain is None or not str(terrain).split():
        return {}
    words = str(terrain).split()
    spec = parse_terrain(" ".join(words))
    if spec.path is not None:
        words[1] = str(Path(spec.path).resolve())
    params: dict[str, object] = {"terrain": " ".join(words)}
    if spec.kind == "flat":
        level = spec.option("level")
        params["surface"] = float(altref) if level is None else float(level)
    return params


def template_params(
    state: Mapping[str, float],
    x: object,
    target: Mapping[str, float] | None = None,
    title: str | None = None,
    integrator: int = 1,
    terrain: str | None = None,
) -> dict[str, object]:
    """Parameters of ``templates/mpl.inp.j2`` for one handoff state and control vector.

    Values are plain Python floats, which Jinja prints with ``repr``: the rendered deck
    holds every number exactly (a deck parsed back gives the same floats). ``integrator``
    is the deck's ``npc(2)``: 1, fixed-step RK4 at ``dt``; 2-5, error-controlled
    Dormand-Prince steps (``docs/deck-reference.md``). ``terrain`` is the ground the deck
    lands on (:func:`terrain_params`; None: the flat ground at ``altref``).
    """
    if integrator not in INTEGRATOR_CODES:
        raise MplcliError(
            f"integrator (npc(2)) must be one of {', '.join(map(str, INTEGRATOR_CODES))}, "
            f"got {integrator!r}"
        )
    vec = as_vector(x)
    params: dict[str, object] = {k: float(state[k]) for k in STATE_PARAMS}
    params.update({name: float(v) for name, v in zip(NAMES, vec, strict=True)})
    aim = {k: float(v) for k, v in {**DEFAULT_TARGET, **(target or {})}.items()}
    params.update(aim)
    params["integrator"] = int(integrator)
    params.update(terrain_params(terrain, aim["altref"]))
    if title is not None:
        params["title"] = title
    return params


def render_state_text(
    state: Mapping[str, float],
    x: object,
    target: Mapping[str, float] | None = None,
    title: str | None = None,
    integrator: int = 1,
    terrain: str | None = None,
) -> str:
    """The MPL deck text for one state and control vector (``integrator``: its ``npc(2)``;
    ``terrain``: the ground it lands on, :func:`terrain_params`)."""
    _checked_template()
    return render_text(TEMPLATE, template_params(state, x, target, title, integrator, terrain))


def render_state_deck(
    state: Mapping[str, float],
    x: object,
    output: str | Path,
    target: Mapping[str, float] | None = None,
    terrain: str | None = None,
) -> None:
    """Render, check and atomically write the MPL deck of one state and control vector
    (``terrain``: the ground it lands on, :func:`terrain_params`)."""
    _checked_template()
    params = template_params(state, x, target, Path(output).name, terrain=terrain)
    render_deck(TEMPLATE, params, output)


def deck_targets() -> tuple[tuple[int, str, int | None], ...]:
    """Per control, ``(event, input name, index or None)``; ``"value"`` is the criterion."""
    return tuple((c.event, c.deck_name, c.deck_index) for c in CONTROLS)


def _sentinel(i: int) -> float:
    # far from every number the deck holds, and distinct per input
    return 7_000_000.25 + i


def check_template(template: str = TEMPLATE) -> None:
    """Check that ``template`` puts every control where :data:`CONTROLS` says, and the
    handoff state on the first event.

    Renders ``template`` (a bundled name or a path) with a distinct sentinel value for each
    control and state input, compiles the deck, and requires each sentinel to be the value
    of exactly one program column: the one :func:`deck_targets` names (for a state input,
    the first event's input of that name).

    Raises
    ------
    MplcliError
        Naming the first misplaced control (or state input), where the table puts it and
        where the template put its value.
    """
    state = {k: _sentinel(i) for i, k in enumerate(STATE_PARAMS)}
    x = np.array([_sentinel(len(STATE_PARAMS) + j) for j in range(DIMS)])
    text = render_text(template, template_params(state, x))
    try:
        program = compile_deck(parse_text(text, f"{template} (control placement check)"))
    except MplcliError as exc:
        raise MplcliError(
            f"{template}: rendered with distinct values for the controls, it is no valid "
            f"deck: {exc}"
        ) from None
    first = program.events[0].number
    wanted: list[tuple[str, str, Key, float]] = [
        ("state input", k, (first, k, None), v) for k, v in state.items()
    ]
    wanted += [("control", c.name, (float(c.event), c.deck_name, c.deck_index), float(v))
               for c, v in zip(CONTROLS, x, strict=True)]  # fmt: skip
    for what, name, key, value in wanted:
        landed = [program.keys[int(i)] for i in np.flatnonzero(program.values == value)]
        if landed != [key]:
            where = ", ".join(format_key(k) for k in landed) or "no numeric input"
            raise MplcliError(
                f"{template}: {what} {name} belongs in {format_key(key)} (the controls "
                f"table, mplcli/mission/controls.py), but the template puts it in {where}"
            )


@functools.cache
def _checked_template() -> None:
    check_template(TEMPLATE)
