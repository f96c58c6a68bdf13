"""The one registry of every deck variable, table and multiplier mplcli knows.

Each :class:`Var` declares a name, a type, a shape (scalar, or an array with 1-based indices
``1..size``), a unit, a default and a description. The parser validates every assignment
against it, ``mplcli check`` reports unknown names with the closest known ones, and
docs/deck-reference.md is generated from it (``python -m mplcli.deck.reference``).

Defaults are the seed's Mars values (its decks' planet constants), not POST's Earth ones.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from types import MappingProxyType

from mplcli.deck.registry_engine import EXTRA_VARS
from mplcli.deck.variables import BOTH, INPUT, INT, OUTPUT, REAL, STRING, TableSpec, Var
from mplcli.environment.geodesy import RE_M, RP_M


def _vars(section: str, rows: Iterable[tuple], role: str = INPUT) -> list[Var]:
    return [Var(n, t, s, u, d, desc, section, role) for (n, t, s, u, d, desc) in rows]


_CONTROL = _vars(
    "Events and run control",
    [
        (
            "event",
            REAL,
            2,
            "-",
            None,
            "`event = N, kind`: opens an event; N its number, kind 0 primary or 1 secondary",
        ),
        (
            "critr",
            STRING,
            1,
            "-",
            None,
            "name of the output variable whose crossing of `value` fires this event",
        ),
        ("value", REAL, 1, "criterion's unit", None, "value of `critr` at which the event fires"),
        ("endphs", INT, 1, "flag", 0, "1 ends the event's input (phase) definition"),
        ("endprb", INT, 1, "flag", 0, "1 ends the problem at this event"),
        ("endjob", INT, 1, "flag", 0, "1 ends the job at this event"),
        ("fesn", REAL, 1, "-", None, "final event number: the event that ends the run"),
        ("maxtim", REAL, 1, "s", 2000.0, "stop when time exceeds this"),
        ("altmax", REAL, 1, "m", 550000.0, "stop when gdalt rises above this"),
        ("altmin", REAL, 1, "m", -3000.0, "stop when gdalt falls below this"),
        ("title", STRING, 1, "-", "", "run title"),
        ("ioflag", INT, 1, "flag", 3, "units of input/output; 3 = metric in, metric out"),
        ("ipro", INT, 1, "flag", -1, "trajectory print flag"),
    ],
)

#: Maximum number of independent and of dependent variables of a search.
SEARCH_SIZE = 50
#: Derived values a search may target or optimize besides the output variables.
SEARCH_OUTPUTS: Mapping[str, str] = MappingProxyType(
    {"dprng1": "horizontal range (m) to the target lonref, latrefgd at the event"}
)
_ANY_OUTPUT = "any output variable (see below) or `dprng1` (horizontal range to the target, m)"

_SEARCH = _vars(
    "Search (targeting and optimization; `$search` block only)",
    [
        (
            "srchm",
            INT,
            1,
            "flag",
            0,
            "search method: 0 none (fly the deck as written); 4 projected gradient (POST's PGA); "
            "5 sequential quadratic programming (scipy SLSQP, in place of POST's NPSOL)",
        ),
        (
            "opt",
            INT,
            1,
            "flag",
            0,
            "optimization: 1 maximize, -1 minimize optvar at event optph; 0 targeting only "
            "(meet the dependent variables' end conditions)",
        ),
        ("optvar", STRING, 1, "-", "", "the cost: " + _ANY_OUTPUT),
        ("optph", REAL, 1, "-", None, "event at which optvar is taken"),
        (
            "maxitr",
            INT,
            1,
            "-",
            -1,
            "iteration limit of the search; below 1 (the default -1) means 25 when srchm is not 0",
        ),
        (
            "ifdeg",
            INT,
            1,
            "flag",
            1,
            "1: angles in u, umin, umax, pert, depval, deptl are in degrees, as everywhere "
            "in the deck; 0: in radians (POST's native unit)",
        ),
        (
            "opttl",
            REAL,
            1,
            "-",
            1e-5,
            "optimality tolerance (mplcli's name): an optimization has converged when the "
            "end conditions hold and the cost changed by less than opttl times "
            "max(|cost at the first guess|, 1) over each of the last two iterations",
        ),
        (
            "indvr",
            STRING,
            SEARCH_SIZE,
            "-",
            None,
            "independent variables: inputs that event indph(i) sets (`'bnkpc(1)'` or "
            "POST's `'bnkpc1'`, `'tdurp'`), or the event's criterion name (or `'value'`) "
            "for its criterion value",
        ),
        ("indph", REAL, SEARCH_SIZE, "-", None, "event that sets independent variable i"),
        (
            "u",
            REAL,
            SEARCH_SIZE,
            "indvr's unit",
            None,
            "first guess of independent variable i (default: the value the deck sets)",
        ),
        ("umin", REAL, SEARCH_SIZE, "indvr's unit", None, "lower bound on u(i) (default: none)"),
        ("umax", REAL, SEARCH_SIZE, "indvr's unit", None, "upper bound on u(i) (default: none)"),
        (
            "pert",
            REAL,
            SEARCH_SIZE,
            "indvr's unit",
            None,
            "finite-difference perturbation of u(i) (default 1e-5 max(1, |u(i)|)); steps "
            "are measured in units of pert, so it also sets the variables' relative scale",
        ),
        ("depvr", STRING, SEARCH_SIZE, "-", None, "dependent variables: " + _ANY_OUTPUT),
        ("depph", REAL, SEARCH_SIZE, "-", None, "event at which dependent variable i is taken"),
        ("depval", REAL, SEARCH_SIZE, "depvr's unit", None, "target of dependent variable i"),
        (
            "deptl",
            REAL,
            SEARCH_SIZE,
            "depvr's unit",
            None,
            "tolerance of dependent variable i (positive): the condition holds within it",
        ),
        (
            "idepvr",
            INT,
            SEARCH_SIZE,
            "flag",
            0,
            "kind of end condition i: 0 equality depvr = depval (within deptl); 1 one-sided "
            "depvr >= depval; -1 one-sided depvr <= depval",
        ),
    ],
)
#: The names only a ``$search`` block may set.
SEARCH_NAMES = frozenset(v.name for v in _SEARCH)

_INTEGRATION = _vars(
    "Numerical integration",
    [
        ("npc", INT, 50, "flag", 0, "POST option flags; see the table of npc flags below"),
        ("dt", REAL, 1, "s", 0.1, "integration time step"),
        ("dltmax", REAL, 1, "s", 1.0, "largest step for variable-step methods"),
        ("dltmin", REAL, 1, "s", 0.05, "smallest step for variable-step methods"),
        ("kstpmx", INT, 1, "-", 5, "maximum integration steps per cycle"),
        ("npinc", INT, 1, "-", 5, "integration steps per cycle"),
    ],
)

_STATE = _vars(
    "Initial state",
    [
        ("gdalt", REAL, 1, "m", 0.0, "geodetic altitude above the reference spheroid"),
        ("gdlat", REAL, 1, "deg", 0.0, "geodetic latitude"),
        ("long", REAL, 1, "deg", 0.0, "longitude, positive east"),
        ("velr", REAL, 1, "m/s", 0.0, "speed relative to the rotating planet"),
        (
            "azvelr",
            REAL,
            1,
            "deg",
            0.0,
            "azimuth of the planet-relative velocity, from north toward east",
        ),
        (
            "gammar",
            REAL,
            1,
            "deg",
            0.0,
            "flight-path angle of the planet-relative velocity, positive above the horizon",
        ),
        ("time", REAL, 1, "s", 0.0, "time at the first event"),
        ("xi", REAL, 1, "m", 0.0, "inertial position x (planet-centred inertial frame)"),
        ("yi", REAL, 1, "m", 0.0, "inertial position y"),
        ("zi", REAL, 1, "m", 0.0, "inertial position z (along the spin axis)"),
        ("vxi", REAL, 1, "m/s", 0.0, "inertial velocity x"),
        ("vyi", REAL, 1, "m/s", 0.0, "inertial velocity y"),
        ("vzi", REAL, 1, "m/s", 0.0, "inertial velocity z"),
    ],
    role=BOTH,
)

_PLANET = _vars(
    "Planet",
    [
        ("re", REAL, 1, "m", RE_M, "equatorial radius"),
        ("rp", REAL, 1, "m", RP_M, "polar radius"),
        ("mu", REAL, 1, "m^3/s^2", 4.28282868534e13, "gravitational parameter"),
        ("omega", REAL, 1, "rad/s", 7.088218e-05, "rotation rate"),
        ("go", REAL, 1, "m/s^2", 3.718, "weight-to-mass factor: mass = weight / go"),
        ("j2", REAL, 1, "-", 1.958616e-03, "zonal harmonic J2"),
        ("j3", REAL, 1, "-", 3.144926e-05, "zonal harmonic J3"),
        ("j4", REAL, 1, "-", -1.889437e-05, "zonal harmonic J4"),
        ("j5", REAL, 1, "-", 2.669248e-06, "zonal harmonic J5"),
        ("j6", REAL, 1, "-", -1.340757e-06, "zonal harmonic J6"),
        ("j7", REAL, 1, "-", 0.0, "zonal harmonic J7"),
        ("j8", REAL, 1, "-", 0.0, "zonal harmonic J8"),
        (
            "mre",
            STRING,
            1,
            "-",
            "u",
            "mean radius for conic calculations; Hollerith `1hu` means (re + rp) / 2",
        ),
    ],
)

_TARGET = _vars(
    "Range to target",
    [
        ("lonref", REAL, 1, "deg", 0.0, "target longitude for down/cross range"),
        ("latrefgd", REAL, 1, "deg", 0.0, "target geodetic latitude for down/cross range"),
        (
            "altref",
            REAL,
            1,
            "m",
            0.0,
            "target geodetic altitude (the landing surface); without a terrain input, "
            "falling through it before the final event stops the run with status impact",
        ),
    ],
)

_ATMOSPHERE = _vars(
    "Atmosphere and winds",
    [
        (
            "atmosk",
            REAL,
            10,
            "-",
            0.0,
            "POST atmosphere constants (accepted for compatibility; unused by mplcli)",
        ),
    ],
)

_AERO = _vars(
    "Aerodynamics and parachute",
    [
        ("sref", REAL, 1, "m^2", 1.0, "aerodynamic reference area"),
        ("rn", REAL, 1, "m", 1.0, "nose radius for Chapman heating"),
        (
            "diamp",
            REAL,
            10,
            "m",
            0.0,
            "parachute diameter (only parachute 1 is modelled): drag cdp1t drgpk q pi diamp^2 / 4 "
            "while npc(32) is non-zero",
        ),
        (
            "parif",
            REAL,
            10,
            "-",
            0.0,
            "parachute inflation parameter: d(diamp1)/dt = V sqrt(rho / parrho) / parif(1), the "
            "equivalent airspeed over parif (the seed's 70 opens 13 m in about 3 s); 0 holds "
            "the diameter",
        ),
        ("drgpk", REAL, 10, "-", 1.0, "parachute drag multiplier"),
        ("idrgp", INT, 10, "flag", 0, "parachute drag option"),
    ],
)

_GUIDANCE = _vars(
    "Guidance (steering polynomials)",
    [
        (
            "iguid",
            INT,
            30,
            "flag",
            0,
            "guidance flags; iguid(1): 0 aero-angle steering (alppc, betpc, bnkpc), 2 "
            "relative Euler angles (yawpc, pitpc, rolpc point engine 1's thrust; aero still "
            "flies alpha, beta, bank), settable at any event; iguid(2)=1 separate channels; "
            "per channel iguid(6..8) (alpha, beta, bank) and iguid(9..11) (yaw, pitch, "
            "roll): 1 re-sets the polynomial at this event, 0 carries it over; an event that "
            "sets a channel's coefficients without its flag re-sets it too",
        ),
        (
            "alppc",
            REAL,
            4,
            "deg, deg/s, ...",
            0.0,
            "angle of attack polynomial: alpha = c1 + c2 t + c3 t^2 + c4 t^3, t = tdurp",
        ),
        ("betpc", REAL, 4, "deg, deg/s, ...", 0.0, "sideslip polynomial in tdurp"),
        ("bnkpc", REAL, 4, "deg, deg/s, ...", 0.0, "bank angle polynomial in tdurp"),
        (
            "yawpc",
            REAL,
            4,
            "deg, deg/s, ...",
            0.0,
            "iguid(1)=2: yaw polynomial in tdurp, the azimuth of the body x axis from north "
            "toward east",
        ),
        (
            "pitpc",
            REAL,
            4,
            "deg, deg/s, ...",
            0.0,
            "iguid(1)=2: pitch polynomial in tdurp, the elevation of the body x axis above "
            "the local horizontal",
        ),
        (
            "rolpc",
            REAL,
            4,
            "deg, deg/s, ...",
            0.0,
            "iguid(1)=2: roll polynomial in tdurp, about the body x axis (yaw, pitch, roll "
            "in that order from the local north-east-down frame)",
        ),
    ],
)

#: Law parameters gpar(1..GPAR_SIZE) (equal to mplcli.engine.guidance.NPAR).
GPAR_SIZE = 20

_CLOSED_LOOP = _vars(
    "Closed-loop guidance (flown inside the engine loop)",
    [
        (
            "guidm",
            INT,
            1,
            "-",
            0,
            "guidance law code (0: none, the deck's steering flies); an event that sets it "
            "non-zero calls the law at once and then every 1/guidhz s; its commands (bank, "
            "throttle, yaw, pitch, roll) replace those channels with constants until the "
            "next cycle",
        ),
        (
            "guidhz",
            REAL,
            1,
            "Hz",
            1.0,
            "guidance rate (positive); the schedule starts at the event that sets guidm",
        ),
        ("gpar", REAL, GPAR_SIZE, "law's", 0.0, "guidance law parameters (see the law)"),
        (
            "navb",
            REAL,
            6,
            "m, m/s",
            0.0,
            "navigation bias added to the state the law sees: north, east, down position "
            "(m), then north, east, down velocity (m/s), in the local frame at the vehicle",
        ),
        (
            "navs",
            REAL,
            6,
            "m, m/s",
            0.0,
            "navigation white-noise sigma, same components as navb: a new Gaussian sample "
            "per guidance cycle",
        ),
        (
            "navsd",
            INT,
            1,
            "-",
            0,
            "seed of the navigation noise (a counter-based generator: the same numbers on "
            "any thread)",
        ),
        (
            "navr",
            REAL,
            2,
            "-",
            0.0,
            "range-proportional down-position error, as a ranging radar's percent-of-range "
            "accuracy: (1) a bias and (2) a white-noise sigma, each a fraction of the height "
            "above altref, added to navb(3) and navs(3)'s error",
        ),
    ],
)

_VEHICLE = _vars(
    "Vehicle and propulsion",
    [
        ("wgtsg", REAL, 1, "N", 0.0, "gross weight (mass = wgtsg / go); re-set at an event"),
        ("wjett", REAL, 1, "N", 0.0, "weight jettisoned at this event"),
        ("wpropi", REAL, 1, "N", 0.0, "initial propellant weight"),
        ("neng", INT, 1, "-", 1, "number of engines"),
        ("ispv", REAL, 10, "s", 0.0, "vacuum specific impulse: mass flow = eta tvc1t / (ispv go)"),
        (
            "iwdf",
            INT,
            10,
            "flag",
            2,
            "flow-rate option; 2 = vacuum thrust / ispv (the one supported)",
        ),
        ("iwpf", INT, 10, "flag", 0, "1 draws the engine's flow from the propellant"),
        ("iengmf", INT, 10, "flag", 0, "engine on (1) or off (0), per engine"),
        ("iengt", INT, 10, "flag", 0, "engine angle option; 0 = fixed gimbal tables"),
        (
            "etapc",
            REAL,
            4,
            "-",
            1.0,
            "throttle polynomial eta = c1 + c2 t + c3 t^2 + c4 t^3 in tdurp (defaults c1 = 1, "
            "c2..c4 = 0); vacuum thrust eta tvc1t; re-set when an event sets a coefficient",
        ),
    ],
)

_PRINT = _vars(
    "Printing",
    [
        ("npvl", INT, 1, "-", 5, "print variables per line"),
        ("pinc", REAL, 1, "s", 2.0, "output interval"),
        ("prnc", INT, 1, "flag", 0, "binary profile flag"),
        ("prnca", INT, 1, "flag", 0, "ascii profile flag"),
        ("prnt", STRING, 200, "-", "", "names of extra variables to print"),
    ],
)

_OUTPUTS = _vars(
    "Output variables (usable as event criteria)",
    [
        ("tdurp", REAL, 1, "s", None, "time since the current phase (event) began"),
        ("ur", REAL, 1, "m/s", None, "planet-relative velocity, north component"),
        ("vr", REAL, 1, "m/s", None, "planet-relative velocity, east component"),
        ("wr", REAL, 1, "m/s", None, "planet-relative velocity, down component"),
        ("wprop", REAL, 1, "N", None, "propellant weight remaining"),
        ("weight", REAL, 1, "N", None, "vehicle weight (mass x go)"),
        ("thrust", REAL, 1, "N", None, "total thrust"),
        ("eta", REAL, 1, "-", None, "throttle setting"),
        ("bnkang", REAL, 1, "deg", None, "bank angle"),
        ("alpha", REAL, 1, "deg", None, "angle of attack"),
        ("beta", REAL, 1, "deg", None, "sideslip angle"),
        ("diamp1", REAL, 1, "m", None, "diameter of parachute 1"),
        ("cd", REAL, 1, "-", None, "drag coefficient"),
        ("cl", REAL, 1, "-", None, "lift coefficient"),
        ("q", REAL, 1, "Pa", None, "dynamic pressure"),
        ("dynp", REAL, 1, "Pa", None, "dynamic pressure (POST name; same as q)"),
        ("mach", REAL, 1, "-", None, "Mach number"),
        ("rho", REAL, 1, "kg/m^3", None, "atmospheric density"),
        ("pres", REAL, 1, "Pa", None, "atmospheric pressure"),
        ("atem", REAL, 1, "K", None, "atmospheric temperature"),
        ("uw", REAL, 1, "m/s", None, "wind, north component"),
        ("vw", REAL, 1, "m/s", None, "wind, east component"),
        ("downrange", REAL, 1, "m", None, "range to the target along the initial heading"),
        ("crossrange", REAL, 1, "m", None, "range to the target across the initial heading"),
    ],
    role=OUTPUT,
)

TABLES: Mapping[str, TableSpec] = MappingProxyType(
    {
        t.name: t
        for t in [
            TableSpec("cdt", "-", "vehicle drag coefficient"),
            TableSpec("clt", "-", "vehicle lift coefficient"),
            TableSpec("cdp1t", "-", "drag coefficient of parachute 1"),
            TableSpec("prest", "ln(Pa)", "natural log of atmospheric pressure"),
            TableSpec("atemt", "K", "atmospheric temperature"),
            TableSpec("denkt", "-", "atmospheric density multiplier"),
            TableSpec("vwut", "m/s", "wind, north component", multiplier="vwum"),
            TableSpec("vwvt", "m/s", "wind, east component", multiplier="vwvm"),
            TableSpec("tvc1t", "N", "engine 1 vacuum thrust"),
            TableSpec("ae1t", "m^2", "engine 1 nozzle exit area"),
            TableSpec(
                "pi1t",
                "deg",
                "engine 1 thrust pitch angle p: thrust along cos p cos y x_b + cos p sin y y_b "
                "- sin p z_b (180: retro at alpha 0; -90: along +z_b, retro at alpha -90)",
            ),
            TableSpec("yi1t", "deg", "engine 1 thrust yaw angle y (positive toward +y_b, right)"),
        ]
    }
)

#: ``$tblmlt`` multipliers: name -> description.
MULTIPLIERS: Mapping[str, str] = MappingProxyType(
    {
        "vwum": "multiplier on the north wind table vwut",
        "vwvm": "multiplier on the east wind table vwvt",
        "cdm": "multiplier on the drag coefficient table cdt",
        "clm": "multiplier on the lift coefficient table clt",
        "denkm": "multiplier on the density multiplier table denkt",
    }
)

#: The npc flags the seed's decks set, and what the values mean here.
NPC_FLAGS: Mapping[int, str] = MappingProxyType(
    {
        1: "conic calculation option (3: Keplerian conic; informational here)",
        2: "integration method (0 or 1: fixed-step 4th-order Runge-Kutta at dt; 2: "
        "Dormand-Prince 5(4) with error control, relative tolerance 1e-9 per step; 3, 4, 5: "
        "the same at 1e-8, 1e-7, 1e-6; dt is then the first and the shortest step)",
        3: "initial velocity input (4: planet-relative velr, azvelr, gammar; "
        "0: inertial vxi, vyi, vzi)",
        4: "initial position input (2: spherical gdalt, gdlat, long; 0: inertial xi, yi, zi)",
        5: "atmosphere model (6: tables prest/atemt/denkt; 0: vacuum; atmos selects named models)",
        6: "wind model (2: tables vwut/vwvt times the vwum/vwvm multipliers; 0: no winds)",
        8: "aerodynamic coefficient option (3: cdt/clt tables)",
        9: "propulsion (1: rocket engines)",
        12: "down/cross range to lonref, latrefgd (2: on; mplcli always computes them)",
        15: "aeroheating (Chapman; informational here)",
        16: "gravity (0 or 2: oblate planet with j2..j8; 1: spherical, mu only)",
        22: "throttle option (2: all four etapc coefficients input)",
        25: "velocity losses (informational here)",
        26: "special aeroheating (informational here)",
        27: "integrate the flow rate of the engines",
        30: "component weight model (0: gross weight wgtsg)",
        32: "parachute drag (2: on, 0: off)",
        40: "reference plane for azimuth and flight-path angle",
    }
)

#: Names that are part of the block syntax rather than variables.
KEYWORDS = frozenset({"table"})


def _extra_vars() -> list[Var]:
    return list(EXTRA_VARS)


def _build() -> Mapping[str, Var]:
    table: dict[str, Var] = {}
    groups = [
        _CONTROL,
        _SEARCH,
        _INTEGRATION,
        _STATE,
        _PLANET,
        _TARGET,
        _ATMOSPHERE,
        _AERO,
        _GUIDANCE,
        _CLOSED_LOOP,
        _VEHICLE,
        _PRINT,
        _OUTPUTS,
        _extra_vars(),
    ]
    for group in groups:
        for var in group:
            if var.name in table:
                raise RuntimeError(f"registry declares {var.name!r} twice")
            table[var.name] = var
    return MappingProxyType(table)


VARIABLES: Mapping[str, Var] = _build()

#: Names a criterion (``critr``) or a table's independent variable may use.
OUTPUT_NAMES = frozenset(v.name for v in VARIABLES.values() if v.is_output) | {"time"}


def lookup(name: str) -> Var | None:
    """The variable called ``name`` (case-insensitive), or ``None``."""
    return VARIABLES.get(name.lower())


def all_names() -> list[str]:
    """Every name a deck may write: variables, multipliers and keywords."""
    return sorted(set(VARIABLES) | set(MULTIPLIERS) | KEYWORDS)


def suggest(name: str, candidates: Sequence[str] | None = None) -> str:
    """`` (did you mean 'critr'?)`` or an empty string."""
    close = difflib.get_close_matches(name, list(candidates or all_names()), n=3, cutoff=0.6)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"
