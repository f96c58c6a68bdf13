"""Flying dispersed descents: case ``k`` of a seed as deck overrides, as one batch, alone.

:func:`disperse` binds a deck to the descent dispersions
(:mod:`mplcli.environment.dispersed`); a case's truth then reaches the engine through
inputs the deck language already has, with no engine change:

- **density**: every ``denkt`` table (constant or 1-D in ``gdalt``; the first event's when
  the deck has none) becomes a table on the dispersion grid, plus the deck's own
  breakpoints, of ``denkt_deck(h) k(h)``;
- **winds**: every ``vwut`` and ``vwvt`` table likewise, ``mean(h) + perturbation(h)``
  (scaled by ``vwum`` / ``vwvm`` like the mean; 1 in the bundled decks);
- **parachute drag**: ``drgpk(1)`` wherever the deck sets it (the first event when it does
  not), times the multiplier;
- **parafoil drag and lift**: the ``cdm`` and ``clm`` multipliers, from the parafoil event
  (the first event after the first that installs a non-zero ``clt``) up to the next event
  that installs ``cdt`` or ``clt``, where the deck's values come back;
- **dry mass**: every ``wgtsg`` becomes ``wpropi + k (wgtsg - wpropi)`` (the propellant in
  force there: full before the engine burns) and every ``wjett`` ``k wjett``;
- **thrust**: every ``tvc1t`` table, times the multiplier.

- **navigation** (what a closed-loop guidance law sees,
  :class:`~mplcli.environment.dispersed.NavigationErrors`): on the first event,
  ``navb(1..6)`` the case's bias, ``navs(1..6)`` its white-noise sigma (north, east, down
  position in m, then velocity in m/s), ``navr(1..2)`` the range-proportional down error
  (its bias and noise sigma, fractions of the height above ``altref``) and ``navsd`` the
  seed of the engine's noise, an integer drawn from the case's own ``navigation_noise``
  stream (:func:`navigation_seed`).
  The open loop never reads them; the guidance laws see the true state plus these errors.

The grid tables carry two extra breakpoints 1 m past the grid's ends, so past them the
table continues the deck's mean (linearly, as the engine extrapolates) plus the
perturbation's end value.

The edits of case ``k`` are ``--set`` overrides (:meth:`DispersedDeck.overrides`), so
``mplcli run DECK --set ...`` re-flies it alone (:func:`case_command`). :func:`fly_cases`
flies many cases from one compiled program (the nominal case's): the inputs and
multipliers are per-trajectory values, the tables' values go into each case's copy of the
program's table pool (their breakpoints, the structure, are every case's). Each trajectory
is flown by the same compiled kernel, so a case flown in a batch lands where it lands
alone.
"""

from __future__ import annotations

import hashlib
import shlex
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from mplcli.deck import Deck, with_overrides
from mplcli.deck.model import Table
from mplcli.deck.registry import VARIABLES
from mplcli.deck.writer import format_scalar
from mplcli.engine import BatchResult, FlightProgram, compile_deck, format_key, run_kernel
from mplcli.engine import layout as L
from mplcli.engine.api import Params, default_threads, values_matrix
from mplcli.engine.program import KERNEL_ARRAYS, Key
from mplcli.environment.dispersed import (
    DescentCase,
    DescentDispersions,
    parse_descent_dispersions,
)
from mplcli.environment.dispersed.models import case_generator
from mplcli.errors import MplcliError

Array = NDArray[np.float64]
DEFAULT_CONFIG_NAME = "descent_dispersions.toml"
#: The tables the profiles replace, and each one's value where a deck has none.
PROFILE_TABLES = {"denkt": 1.0, "vwut": 0.0, "vwvt": 0.0}
#: Extra breakpoints past the grid's ends (m): the perturbation stays constant past them.
END_MARGIN_M = 1.0
#: The navigation inputs of the engine (bias, noise sigma: north, east, down, then the
#: velocity's; the noise seed).
NAV_BIAS, NAV_SIGMA, NAV_SEED = "navb", "navs", "navsd"
#: The range-proportional down error: its bias and noise sigma, fractions of the height.
NAV_RANGE = "navr"
#: ``navsd`` is drawn in ``1 .. NAV_SEED_MAX`` (an integer a double holds exactly).
NAV_SEED_MAX = 2**31 - 1


def navigation_seed(case: DescentCase) -> int:
    """The engine's navigation-noise seed of ``case``: the first draw of its own
    ``navigation_noise`` stream; 0 (the seed does not matter) for a case without noise,
    the nominal case among them."""
    nav = case.navigation
    if case.index < 0 or not (np.any(nav.noise_sigma) or nav.range_sigma):
        return 0
    rng = case_generator(case.seed, case.index, "navigation_noise")
    return int(rng.integers(1, NAV_SEED_MAX, endpoint=True))


def _flies_navigation() -> bool:
    """Whether the deck language has the navigation inputs (the engine reads them)."""
    return all(name in VARIABLES for name in (NAV_BIAS, NAV_SIGMA, NAV_SEED, NAV_RANGE))


def default_config_text() -> str:
    """The bundled default configuration's TOML text."""
    return resources.files("mplcli.data").joinpath(DEFAULT_CONFIG_NAME).read_text("utf-8")


def load_descent_dispersions(path: str | Path | None = None) -> DescentDispersions:
    """Read a descent-dispersion configuration, or the bundled default when ``path`` is None."""
    if path is None:
        return parse_descent_dispersions(
            default_config_text(), f"mplcli/data/{DEFAULT_CONFIG_NAME}"
        )
    p = Path(path)
    if not p.is_file():
        raise MplcliError(f"{p}: config file not found")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise MplcliError(f"{p}: expected a TOML text file, found bytes that are not "
                          f"UTF-8 text (at byte {exc.start})") from None  # fmt: skip
    return parse_descent_dispersions(text, str(p))


@dataclass(frozen=True)
class CaseEdits:
    """What one case changes in the deck: input values (program keys), multipliers
    (``(event, name)``) and tables (``(event, name)``), each at the event that sets it."""

    inputs: Mapping[Key, float]
    multipliers: Mapping[tuple[float, str], float]
    tables: Mapping[tuple[float, str], Table]

    def values(self) -> dict[Key, float]:
        """The per-trajectory values: inputs and multipliers by program key."""
        out = dict(self.inputs)
        out.update({(ev, name, None): v for (ev, name), v in self.multipliers.items()})
        return out


def _typed(name: str, value: float) -> float | int:
    """``value`` as the deck variable ``name`` takes it (an integer for an integer input)."""
    var = VARIABLES.get(name)
    return int(value) if var is not None and var.type == "int" else value


def _label(number: float) -> str:
    return str(int(number)) if float(number).is_integer() else repr(float(number))


def table_text(table: Table) -> str:
    """A table as the value of a ``table@N=`` override (deck syntax, one line, numbers in
    their shortest round-trip form)."""
    head = [f"'{table.name}'", str(table.ndim)]
    if table.ndim == 0:
        return ", ".join([*head, format_scalar(table.values[0])])
    flags = [str(f) for f in table.flags]
    if table.ndim == 1:
        pairs = [format_scalar(v) for xv in zip(table.x, table.values, strict=True) for v in xv]
        return ", ".join([*head, f"'{table.x_var}'", str(len(table.x)), *flags, *pairs])
    body: list[str] = []
    for y, row in zip(table.y, table.values, strict=True):
        body.append(format_scalar(y))
        body += [format_scalar(v) for xv in zip(table.x, row, strict=True) for v in xv]
    counts = [str(len(table.x)), str(len(table.y))]
    return ", ".join([*head, f"'{table.x_var}'", f"'{table.y_var}'", *counts, *flags, *body])


def _table_at(table: Table | None, default: float, x: Array) -> Array:
    """A constant or 1-D table at ``x``, extrapolated linearly past its ends as the engine does."""
    if table is None:
        return np.full_like(x, default)
    if table.ndim == 0 or len(table.x) == 1:
        return np.full_like(x, float(table.values[0]))
    xs = np.asarray(table.x, dtype=float)
    ys = np.asarray(table.values, dtype=float)
    out = np.interp(x, xs, ys)
    lo, hi = x < xs[0], x > xs[-1]
    out[lo] = ys[0] + (ys[1] - ys[0]) * (x[lo] - xs[0]) / (xs[1] - xs[0])
    out[hi] = ys[-1] + (ys[-1] - ys[-2]) * (x[hi] - xs[-1]) / (xs[-1] - xs[-2])
    return out


@dataclass(frozen=True)
class _Plan:
    """Where each dispersion goes in the deck (event numbers and deck values)."""

    profiles: tuple[tuple[float, str, Table | None], ...]  # (event, name, the deck's table)
    drgpk: tuple[tuple[float, float], ...]  # (event, deck value)
    foil: tuple[tuple[float, str, float, bool], ...]  # (event, cdm/clm, value, scaled)
    weights: tuple[tuple[float, float, float], ...]  # (event, wgtsg, propellant in force)
    jettisons: tuple[tuple[float, float], ...]  # (event, wjett)
    thrust: tuple[tuple[float, Table], ...]  # (event, tvc1t)


def _number(value: object) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def _profile_rows(deck: Deck) -> list[tuple[float, str, Table | None]]:
    rows: list[tuple[float, str, Table | None]] = []
    for name in PROFILE_TABLES:
        found = [(e.number, name, e.tables[name]) for e in deck.events if name in e.tables]
        for number, _, table in found:
            if table.ndim == 2 or (table.ndim == 1 and table.x_var != "gdalt"):
                raise MplcliError(
                    f"{deck.path}: event {_label(number)}: table {name} must be constant or "
                    f"1-D in gdalt to take an altitude profile (it is {table.ndim}-D in "
                    f"{table.x_var})"
                )
        rows += found or [(deck.events[0].number, name, None)]
    return rows


def _drgpk(deck: Deck, inputs: Sequence[Mapping[str, object]]) -> list[tuple[float, float]]:
    rows = []
    for event, given in zip(deck.events, inputs, strict=True):
        elements = given.get("drgpk")
        if isinstance(elements, Mapping) and (v := _number(elements.get(1))) is not None:
            rows.append((event.number, v))
    default = _number(VARIABLES["drgpk"].default)
    return rows or [(deck.events[0].number, 1.0 if default is None else default)]


def _in_force(deck: Deck, name: str, upto: int) -> float:
    """The multiplier ``name`` in force once event index ``upto`` has applied (1 if unset)."""
    value = 1.0
    for event in deck.events[: upto + 1]:
        value = event.multipliers.get(name, value)
    return value


def _foil(deck: Deck) -> list[tuple[float, str, float, bool]]:
    """The parafoil phase's multiplier edits: ``(event, name, deck value, scaled)``."""
    events = deck.events
    start = next(
        (i for i, e in enumerate(events) if i > 0 and "clt" in e.tables
         and any(float(v) != 0.0 for v in np.ravel(e.tables["clt"].values))),
        None,
    )  # fmt: skip
    if start is None:
        return []
    end = next(
        (i for i in range(start + 1, len(events)) if {"cdt", "clt"} & set(events[i].tables)),
        None,
    )
    rows: list[tuple[float, str, float, bool]] = []
    for name in ("cdm", "clm"):
        rows.append((events[start].number, name, _in_force(deck, name, start), True))
        for i in range(start + 1, len(events) if end is None else end):
            if name in events[i].multipliers:
                rows.append((events[i].number, name, events[i].multipliers[name], True))
        if end is not None:
            rows.append((events[end].number, name, _in_force(deck, name, end), False))
    return rows


def _weights(
    deck: Deck, inputs: Sequence[Mapping[str, object]]
) -> list[tuple[float, float, float]]:
    rows = []
    propellant = 0.0
    for event, given in zip(deck.events, inputs, strict=True):
        propellant = _number(given.get("wpropi")) or propellant
        if (w := _number(given.get("wgtsg"))) is not None:
            rows.append((event.number, w, propellant))
    return rows


def _plan(deck: Deck) -> _Plan:
    if not deck.events:
        raise MplcliError(f"{deck.path}: the deck has no events")
    events = deck.events
    inputs = [dict(deck.search, **events[0].inputs), *(dict(e.inputs) for e in events[1:])]
    return _Plan(
        profiles=tuple(_profile_rows(deck)),
        drgpk=tuple(_drgpk(deck, inputs)),
        foil=tuple(_foil(deck)),
        weights=tuple(_weights(deck, inputs)),
        jettisons=tuple(
            (e.number, v)
            for e, i in zip(events, inputs, strict=True)
            if (v := _number(i.get("wjett"))) is not None
        ),  # fmt: skip
        thrust=tuple((e.number, e.tables["tvc1t"]) for e in events if "tvc1t" in e.tables),
    )


def _scaled(table: Table, k: float) -> Table:
    if table.ndim == 2:
        values: tuple = tuple(tuple(k * float(v) for v in row) for row in table.values)
    else:
        values = tuple(k * float(v) for v in table.values)
    return replace(table, values=values, loc=None)


def _grid(config: DescentDispersions, deck_table: Table | None) -> Array:
    """The breakpoints of a profile table: the grid, the deck table's breakpoints inside
    it, and one point just past each end."""
    g = config.grid
    inside = [] if deck_table is None or deck_table.ndim == 0 else [
        x for x in deck_table.x if g.bottom_m < x < g.top_m
    ]  # fmt: skip
    ends = [g.bottom_m - END_MARGIN_M, g.top_m + END_MARGIN_M]
    return np.unique(np.concatenate([g.nodes, np.asarray(inside, dtype=float), ends]))


def _profile_table(
    config: DescentDispersions, case: DescentCase, name: str, deck_table: Table | None
) -> Table:
    x = _grid(config, deck_table)
    mean = _table_at(deck_table, PROFILE_TABLES[name], x)
    if name == "denkt":
        values = mean * case.density.multiplier(x)
    else:
        north, east = case.wind.at(x)
        values = mean + (north if name == "vwut" else east)
    return Table(name, 1, "gdalt", None, tuple(x.tolist()), (), tuple(values.tolist()), (1, 1, 1))


@dataclass(frozen=True, eq=False)
class DispersedDeck:
    """A deck bound to descent dispersions: where each model goes in it, and the compiled
    program of its nominal case, whose structure every case shares.

    Build with :func:`disperse`. ``case`` arguments are a :class:`DescentCase` or a case
    index (drawn from ``dispersions``).
    """

    deck: Deck
    dispersions: DescentDispersions
    program: FlightProgram
    plan: _Plan

    def draw(self, case: DescentCase | int) -> DescentCase:
        """``case`` itself, or case ``case`` of the dispersions."""
        return case if isinstance(case, DescentCase) else self.dispersions.case(int(case))

    def edits(self, case: DescentCase | int) -> CaseEdits:
        """What ``case`` changes in the deck."""
        c = self.draw(case)
        plan, v = self.plan, c.vehicle
        inputs: dict[Key, float] = {(ev, "drgpk", 1): value * v.parachute_cd
                                    for ev, value in plan.drgpk}  # fmt: skip
        for ev, w, p in plan.weights:
            inputs[(ev, "wgtsg", None)] = w if v.mass == 1.0 else p + v.mass * (w - p)
        for ev, w in plan.jettisons:
            inputs[(ev, "wjett", None)] = v.mass * w
        if _flies_navigation():
            first = self.deck.events[0].number
            nav = c.navigation
            for i in range(6):
                inputs[(first, NAV_BIAS, i + 1)] = float(nav.bias[i])
                inputs[(first, NAV_SIGMA, i + 1)] = float(nav.noise_sigma[i])
            inputs[(first, NAV_SEED, None)] = float(navigation_seed(c))
            inputs[(first, NAV_RANGE, 1)] = float(nav.range_bias)
            inputs[(first, NAV_RANGE, 2)] = float(nav.range_sigma)
        multipliers = {
            (ev, name): value * (v.parafoil_cd if name == "cdm" else v.parafoil_cl)
            if scaled else value
            for ev, name, value, scaled in plan.foil
        }  # fmt: skip
        tables = {
            (ev, name): _profile_table(self.dispersions, c, name, table)
            for ev, name, table in plan.profiles
        }
        tables.update({(ev, "tvc1t"): _scaled(t, v.thrust) for ev, t in plan.thrust})
        return CaseEdits(inputs, multipliers, tables)

    def overrides(self, case: DescentCase | int) -> list[str]:
        """``case`` as ``--set`` overrides: ``mplcli run DECK --set ...`` flies it alone."""
        edits = self.edits(case)
        out = [f"{format_key(key)}={format_scalar(_typed(key[1], value))}"
               for key, value in edits.inputs.items()]  # fmt: skip
        out += [f"{name}@{_label(ev)}={format_scalar(value)}"
                for (ev, name), value in edits.multipliers.items()]  # fmt: skip
        out += [f"table@{_label(ev)}={table_text(t)}" for (ev, _), t in edits.tables.items()]
        return out

    def case_deck(self, case: DescentCase | int) -> Deck:
        """The deck of ``case``: the deck with :meth:`overrides` applied (as ``--set`` does)."""
        return with_overrides(self.deck, self.overrides(case))

    def case_program(self, case: DescentCase | int) -> FlightProgram:
        """:attr:`program` with the table values of ``case`` in its pool (its per-trajectory
        values are :meth:`CaseEdits.values`)."""
        return _with_pool(self.program, _pool(self.program, self.edits(case)))


def disperse(deck: Deck, dispersions: DescentDispersions | None = None) -> DispersedDeck:
    """Bind ``deck`` to ``dispersions`` (the bundled configuration by default).

    Raises
    ------
    MplcliError
        For a deck whose density or wind table cannot take an altitude profile (2-D, or
        1-D in another variable than ``gdalt``).
    """
    config = load_descent_dispersions() if dispersions is None else dispersions
    plan = _plan(deck)
    probe = DispersedDeck(deck, config, compile_deck(deck), plan)  # checks the deck first
    program = compile_deck(probe.case_deck(config.nominal_case()))
    return DispersedDeck(deck, config, program, plan)


def _slots(program: FlightProgram) -> dict[tuple[float, str], tuple[int, int, int, int]]:
    """Per ``(event, table)`` the program installs: ``(ndim, values offset, breakpoints
    offset, number of values)`` in its pool."""
    a = program.arrays
    out = {}
    for e, info in enumerate(program.events):
        for j in range(int(a["tas_ptr"][e]), int(a["tas_ptr"][e + 1])):
            h = a["hdr"][int(a["tas_tid"][j])]
            ndim, nx, ny = int(h[L.H_NDIM]), int(h[L.H_NX]), int(h[L.H_NY])
            count = 1 if ndim == 0 else nx * (ny if ndim == 2 else 1)
            key = (info.number, L.TABLE_ROLES[int(a["tas_role"][j])])
            out[key] = (ndim, int(h[L.H_VOFF]), int(h[L.H_XOFF]), count)
    return out


def _pool(program: FlightProgram, edits: CaseEdits) -> Array:
    pool = np.array(program.arrays["pool"])
    slots = _slots(program)
    for key, table in edits.tables.items():
        ndim, voff, xoff, count = slots[key]
        flat = np.ravel(np.asarray(table.values, dtype=float))
        if ndim != table.ndim or flat.size != count or (
            ndim == 1 and not np.array_equal(pool[xoff : xoff + count], table.x)
        ):  # fmt: skip
            raise MplcliError(f"table {key[1]} at event {_label(key[0])} does not fit the program")
        pool[voff : voff + count] = flat
    return pool


def _with_pool(program: FlightProgram, pool: Array) -> FlightProgram:
    pool.setflags(write=False)
    arrays = dict(program.arrays)
    arrays["pool"] = pool
    digest = hashlib.sha256((program.structure_digest + "pool").encode() + pool.tobytes())
    return replace(program, arrays=MappingProxyType(arrays), structure_digest=digest.hexdigest())


def _same_layout(a: FlightProgram, b: FlightProgram) -> bool:
    return a.keys == b.keys and all(
        np.array_equal(a.arrays[n], b.arrays[n]) for n in KERNEL_ARRAYS if n != "pool"
    )


def fly_cases(
    dispersed: DispersedDeck,
    cases: Iterable[DescentCase | int],
    params: Params | None = None,
    record: bool = True,
    threads: int | None = None,
) -> BatchResult:
    """Fly ``cases`` through the dispersed deck: row ``i`` of the result is ``cases[i]``.

    Parameters
    ----------
    dispersed
        The deck and its dispersions (:func:`disperse`).
    cases
        Case indices (drawn from ``dispersed.dispersions``) or drawn cases.
    params
        More per-trajectory values, as :func:`mplcli.engine.fly_batch` takes them (controls,
        initial states), scalars or arrays with one value per case; they may not set what
        the dispersions set.
    record
        Keep the ``pinc`` rows (``False``: only the start, events, cut-off and stop).
    threads
        Threads to fly on (default :func:`mplcli.engine.api.default_threads`); the numbers
        do not depend on it.

    Returns
    -------
    BatchResult
        Of :attr:`DispersedDeck.program` (the nominal case's); each row was flown with its
        case's tables.
    """
    drawn = [dispersed.draw(c) for c in cases]
    if not drawn:
        raise MplcliError("no cases to fly")
    program = dispersed.program
    edits = [dispersed.edits(c) for c in drawn]
    per_case = [e.values() for e in edits]
    extra = dict(params or {})
    taken = {program.column_of(k) for k in per_case[0]}
    clash = [k for k in extra if program.column_of(k) in taken]
    if clash:
        raise MplcliError(f"params set {clash[0]!r}, which the dispersions set per case")
    columns = {key: np.array([row[key] for row in per_case]) for key in per_case[0]}
    values = values_matrix(program, {**columns, **extra}, len(drawn))
    if _same_layout(program, compile_deck(dispersed.case_deck(drawn[0]))):
        programs = [_with_pool(program, _pool(program, e)) for e in edits]
    else:
        # identical tables share one pool slot, and the nominal case's tables do not all
        # stay identical once dispersed: compile every case's deck
        programs = [compile_deck(dispersed.case_deck(c)) for c in drawn]
        values = np.vstack([values_matrix(p, {**{k: v[i] for k, v in columns.items()},
                                              **_row(extra, i)}, 1)
                            for i, p in enumerate(programs)])  # fmt: skip
    count = default_threads() if threads is None else int(threads)

    def fly_one(i: int) -> BatchResult:
        return run_kernel(programs[i], values[i : i + 1], record, threads=1)

    if count > 1 and len(drawn) > 1:
        with ThreadPoolExecutor(max_workers=min(count, len(drawn))) as pool:
            parts = list(pool.map(fly_one, range(len(drawn))))
    else:
        parts = [fly_one(i) for i in range(len(drawn))]
    return _concat(program, values, parts)


def _row(params: Mapping[object, object], i: int) -> dict[object, float]:
    """Row ``i`` of per-trajectory ``params`` (scalars broadcast)."""
    out = {}
    for key, value in params.items():
        arr = np.asarray(value, dtype=float)
        out[key] = float(arr) if arr.ndim == 0 else float(arr[i])
    return out


def _concat(program: FlightProgram, values: Array, parts: Sequence[BatchResult]) -> BatchResult:
    sizes = [len(p.records) for p in parts]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    return BatchResult(
        program=program, values=values, records=np.concatenate([p.records for p in parts]),
        offsets=offsets, final=np.concatenate([p.final for p in parts]),
        event_state=np.concatenate([p.event_state for p in parts]),
        event_time=np.concatenate([p.event_time for p in parts]),
        event_row=np.concatenate([p.event_row for p in parts]),
        misc=np.concatenate([p.misc for p in parts]),
        guidance=np.concatenate([np.asarray(p.guidance) for p in parts]),
    )  # fmt: skip


def case_command(deck_path: str | Path, dispersed: DispersedDeck, case: DescentCase | int) -> str:
    """The shell command that re-flies ``case`` alone: ``mplcli run DECK --set ...``."""
    words = ["mplcli", "run", str(deck_path)]
    for text in dispersed.overrides(case):
        words += ["--set", text]
    return shlex.join(words)
