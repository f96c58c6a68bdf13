"""Compile a :class:`~mplcli.deck.Deck` into an immutable flight program.

A :class:`FlightProgram` separates a deck into

- its **structure**: the events (number, kind, criterion, end flags), which settings each
  event assigns, which tables it installs, when a steering channel is re-set, and the
  table pool; and
- its **values**: one float per numeric input of every event (criterion values included),
  keyed by ``(event_number, name, index)``; ``index`` is ``None`` for scalars and the
  1-based element for arrays (``(30.0, "bnkpc", 1)``), ``"value"`` names an event's
  criterion value (``(25.0, "value", None)``).

Batch mode flies one structure with many value rows. Decks that differ only in numbers
compile to the same structure (:attr:`FlightProgram.structure_digest`).

**Steering channels** (``alpha``, ``beta``, ``bnkang``: ``alppc``, ``betpc``, ``bnkpc``;
throttle ``eta``: ``etapc``; the relative Euler angles yaw, pitch, roll of ``iguid(1) = 2``:
``yawpc``, ``pitpc``, ``rolpc``). Coefficients persist from event to event like every
input. At each event a channel is *re-set* (its polynomial restarts in ``tdurp`` from this
event with the coefficients now held) when the event sets its flag to 1 (``iguid(6)``,
``iguid(7)``, ``iguid(8)`` for alpha, beta, bank; ``iguid(9)``, ``iguid(10)``,
``iguid(11)`` for yaw, pitch, roll), or sets any of its coefficients without setting the
flag to 0. Otherwise the channel is *carried over*: the same polynomial keeps running on
its old time origin, so the angle is continuous. The throttle has no flag: it is re-set
when an event sets an ``etapc`` coefficient. ``iguid(1)`` (0: aero angles, 2: Euler
angles) may change at any event; it selects how engine 1's thrust is pointed (see
:mod:`.frames`). A closed-loop guidance law (``guidm``, see :mod:`.guidance`) overrides
the channels it commands with constants at each guidance cycle.

**Terrain** (``terrain``, first event only; see :mod:`.ground` and
:mod:`mplcli.environment.terrain.spec`) is loaded when the deck is compiled: a grid's axes
and heights follow the tables in the pool, its description fills the ``trn...`` settings.
Without the input (or with ``'flat'``) the ground is flat at ``altref``: those settings
are zeros and the pool holds only the tables.

**Tables** are interpolated linearly and extrapolated linearly past their ends whatever
their flag fields (the ``1, 1, 1`` after the counts) say. An atmosphere table's independent
variable must be known before the atmosphere (gdalt, time, tdurp, velr, ...); wind tables
may also use rho, pres, atem; aerodynamic and engine tables may also use mach and q.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType

import numpy as np

from mplcli.deck.model import Deck, Event, Table
from mplcli.deck.registry import VARIABLES
from mplcli.engine import layout as L
from mplcli.engine.ground import pack_terrain
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.errors import DeckError, Diagnostic, MplcliError

Key = tuple[float, str, "int | None"]

_FIRST_ONLY_SCALARS = {
    "re", "rp", "mu", "omega", "go", "j2", "j3", "j4", "j5", "j6", "j7", "j8",
    "lonref", "latrefgd", "altref", "gdalt", "gdlat", "long", "velr", "azvelr", "gammar",
    "time", "xi", "yi", "zi", "vxi", "vyi", "vzi", "gasr", "gasgam", "atmrho0", "atmhs",
    "atmtem",
}  # fmt: skip
_PHASE_SCALARS = {"dt", "pinc", "maxtim", "altmin", "altmax", "sref", "parrho", "guidm",
                  "guidhz", "navsd"}  # fmt: skip
#: Guidance arrays: name -> (first settings slot, size).
_GUIDANCE_ARRAYS = {"gpar": (L.S_GPAR, L.NPAR_G), "navb": (L.S_NAVB, 6), "navs": (L.S_NAVS, 6),
                    "navr": (L.S_NAVR, 2)}  # fmt: skip
_STATE_OPS = {"wgtsg": L.OP_SET_WEIGHT, "wjett": L.OP_SUB_WEIGHT, "wpropi": L.OP_SET_WPROP}
_MULTIPLIERS = {"vwum", "vwvm", "cdm", "clm", "denkm"}
_COEFFS = {"alppc": L.CH_ALPHA, "betpc": L.CH_BETA, "bnkpc": L.CH_BANK, "etapc": L.CH_ETA,
           "yawpc": L.CH_YAW, "pitpc": L.CH_PITCH, "rolpc": L.CH_ROLL}  # fmt: skip
#: Inputs accepted for compatibility with POST decks but not used by the engine.
INFORMATIONAL = frozenset(
    {"title", "ioflag", "ipro", "maxitr", "opt", "srchm", "dltmax", "dltmin", "kstpmx",
     "npinc", "rn", "mre", "neng", "npvl", "prnc", "prnca", "prnt", "atmosk", "idrgp",
     "iengt", "endphs", "endprb", "endjob", "event", "critr", "value", "fesn"}
)  # fmt: skip
_NPC_USED = {2, 3, 4, 5, 6, 12, 16, 32}


def _default_settings() -> np.ndarray:
    s0 = np.zeros(L.NS)
    for name, slot in L.S.items():
        var = VARIABLES.get(name)
        if var is not None and isinstance(var.default, (int, float)):
            s0[slot] = float(var.default)
    for name in ("parif1", "drgpk1", "iengmf1", "iwpf1", "ispv1", "diamp1"):
        var = VARIABLES[name[:-1]]
        s0[L.S[name]] = float(var.default) if isinstance(var.default, (int, float)) else 0.0
    for name in ("cdm", "clm", "denkm", "vwum", "vwvm"):
        s0[L.S[name]] = 1.0
    for ch_slot in L.CHANNEL_SLOTS:
        for j in range(4):
            s0[ch_slot + j] = 0.0
    s0[L.S_ETAPC] = 1.0  # registry: etapc default 1 (full throttle) for c1, 0 for c2..c4
    s0[L.S["npc3"]] = 4.0
    s0[L.S["npc4"]] = 2.0
    s0[L.S["npc16"]] = 0.0
    s0[L.S["npc32"]] = 0.0
    s0[L.S_CUTOFF] = 0.0
    s0[L.S_WJETT] = 0.0
    return s0


@dataclass(frozen=True)
class EventInfo:
    """What the program knows about one event (for reports)."""

    number: float
    label: str
    kind: int
    criterion: str | None
    value: float | None
    final: bool


@dataclass(frozen=True, eq=False)
class FlightProgram:
    """A compiled deck: structure arrays for the kernel plus the baseline values.

    Build with :func:`compile_deck`; never mutate ``arrays`` or ``values``.
    """

    deck_path: str
    deck_sha256: str
    events: tuple[EventInfo, ...]
    keys: tuple[Key, ...]
    values: np.ndarray
    arrays: Mapping[str, np.ndarray]
    structure_digest: str
    ignored: tuple[str, ...] = ()
    column: Mapping[Key, int] = field(default_factory=lambda: MappingProxyType({}))

    def value(self, key: Key | str) -> float:
        """The baseline value of one key (see :func:`parse_key` for the string form)."""
        return float(self.values[self.column_of(key)])

    def column_of(self, key: Key | str) -> int:
        """The values column of ``key``; :class:`MplcliError` if the deck does not set it."""
        k = parse_key(key, self.events[0].number) if isinstance(key, str) else _norm(key)
        if k not in self.column:
            ev_keys = [self_key for self_key in self.keys if self_key[0] == k[0]]
            hint = ", ".join(format_key(x) for x in ev_keys[:12]) or "none"
            raise MplcliError(
                f"{self.deck_path}: {format_key(k)} is not a numeric input the deck sets "
                f"(event {k[0]:g} sets: {hint}); add it to the deck to vary it"
            )
        return self.column[k]


def _norm(key: Key) -> Key:
    number, name, index = key
    return (float(number), str(name).lower(), None if index is None else int(index))


def format_key(key: Key) -> str:
    """``bnkpc(1)@30`` style text for a key."""
    number, name, index = key
    text = name if index is None else f"{name}({index})"
    return f"{text}@{number:g}"


def parse_key(text: str, first_event: float) -> Key:
    """Parse ``name``, ``name(i)``, ``name@N``, ``name(i)@N`` or ``value@N`` into a key."""
    raw = text.strip().lower()
    number = first_event
    if "@" in raw:
        raw, _, ev = raw.partition("@")
        try:
            number = float(ev)
        except ValueError:
            raise MplcliError(f"key {text!r}: {ev!r} is not an event number") from None
    index: int | None = None
    if "(" in raw:
        name, _, rest = raw.partition("(")
        try:
            index = int(rest.rstrip(")").strip())
        except ValueError:
            raise MplcliError(f"key {text!r}: expected name(i) with an integer i") from None
    else:
        name = raw
    return (number, name.strip(), index)


class _Compiler:
    def __init__(self, deck: Deck) -> None:
        self.deck = deck
        self.s0 = _default_settings()
        self.keys: list[Key] = []
        self.values: list[float] = []
        self.asg: list[list[tuple[int, int, int]]] = []
        self.tas: list[list[tuple[int, int]]] = []
        self.hdr: list[list[int]] = []
        self.px: list[float] = []
        self.pv: list[float] = []
        self.table_ids: dict[tuple, int] = {}
        self.ignored: set[str] = set()
        self.atmos: str = ""
        self.npc5: int = 0
        self.npc6: int = 0
        self.npc2: int = 1
        self.terrain: tuple[Event, str] | None = None  # the event setting it, and its text
        self.pool_tail = np.empty(0)  # a terrain grid's axes and heights, after the tables
        # iguid(1) becomes a setting only in decks that steer by Euler angles somewhere
        self.euler = any(_iguid1(ev) == L.STEER_EULER for ev in deck.events)

    def fail(self, event: Event, message: str) -> MplcliError:
        where = f"{self.deck.path}: event {event.label}"
        return MplcliError(f"{where}: {message}")

    def column(self, key: Key, value: float) -> int:
        self.keys.append(key)
        self.values.append(float(value))
        return len(self.values) - 1

    # --- inputs ----------------------------------------------------------------------
    def inputs(self, e: int, event: Event, inputs: Mapping) -> list[tuple[int, int, int]]:
        out: list[tuple[int, int, int]] = []
        first = e == 0
        for name, val in inputs.items():
            items = list(val.items()) if isinstance(val, Mapping) else [(None, val)]
            for index, v in items:
                target = self.target(event, first, name, index, v)
                if target is None:
                    continue
                slot, op = target
                col = self.column((event.number, name, index), float(v))
                out.append((slot, op, col))
        return out

    def target(self, ev: Event, first: bool, name: str, index: int | None, v: object):
        if name in INFORMATIONAL:
            if name not in {"event", "critr", "value", "endphs", "endprb", "endjob", "fesn"}:
                self.ignored.add(name)
            return None
        if name == "terrain":
            if not first:
                raise self.fail(ev, "terrain (the ground under the vehicle) can only be set "
                                "at the first event")  # fmt: skip
            self.terrain = (ev, str(v))
            return None
        if name == "atmos":
            if not first:
                raise self.fail(
                    ev, "atmos (the atmosphere model) can only be set at the first event"
                )
            text = str(v).strip().lower()
            if text and text not in L.ATMOS_CODES:
                raise self.fail(ev, f"atmos = {v!r}: expected one of {', '.join(L.ATMOS_CODES)}")
            self.atmos = text
            return None
        if isinstance(v, str):
            self.ignored.add(name)
            return None
        if name in _FIRST_ONLY_SCALARS:
            if not first:
                raise self.fail(
                    ev,
                    f"{name} can only be set at the first event (planet, target and initial state)",
                )
            return L.S[name], L.OP_SET
        if name in _PHASE_SCALARS:
            return L.S[name], L.OP_SET
        if name in _STATE_OPS:
            return L.S[name], _STATE_OPS[name]
        if name in _COEFFS:
            return L.CHANNEL_SLOTS[_COEFFS[name]] + int(index or 1) - 1, L.OP_SET
        if name == "npc":
            return self.npc(ev, first, int(index or 1), v)
        if name == "iguid":
            if index == 1 and v not in (L.STEER_AERO, L.STEER_EULER):
                raise self.fail(
                    ev,
                    f"iguid(1) = {v}: expected 0 (aero-angle steering) or 2 (relative "
                    "Euler angles yawpc, pitpc, rolpc)",
                )
            if index == 1 and self.euler:
                return L.S_IGUID1, L.OP_SET
            return None
        if name in _GUIDANCE_ARRAYS:
            first_slot, size = _GUIDANCE_ARRAYS[name]
            k = int(index or 1)
            if not 1 <= k <= size:
                raise self.fail(ev, f"{name}({k}): the index must be 1..{size}")
            return first_slot + k - 1, L.OP_SET
        if name in ("diamp", "parif", "drgpk", "iengmf", "iwpf", "ispv", "iwdf"):
            return self.per_engine(ev, name, int(index or 1), v)
        self.ignored.add(name if index is None else f"{name}({index})")
        return None

    def npc(self, ev: Event, first: bool, k: int, v: object):
        iv = int(v)  # type: ignore[call-overload]
        if k not in _NPC_USED:
            self.ignored.add(f"npc({k})")
            return None
        if k == 32:
            return L.S["npc32"], L.OP_SET
        if not first:
            raise self.fail(ev, f"npc({k}) can only be set at the first event")
        if k == 12:
            return None  # down/cross range are always computed
        allowed = {
            2: set(L.INTEGRATORS),
            3: {0, 1, 4},
            4: {0, 1, 2},
            5: {0, 6},
            6: {0, 2},
            16: {0, 1, 2},
        }[k]
        if iv not in allowed:
            what = {
                2: "integration method (0 or 1: RK4 at dt; 2, 3, 4, 5: Dormand-Prince 5(4) "
                "with error control at relative tolerance 1e-9, 1e-8, 1e-7, 1e-6)",
                3: "velocity input (4 or 0)",
                4: "position input (2 or 0)",
                5: "atmosphere (6: tables, 0: none; or set atmos = 'glenn' / 'exponential')",
                16: "gravity (0/2 oblate, 1 spherical)",
            }
            raise self.fail(ev, f"npc({k}) = {iv} is not supported: {what[k]}")
        if k == 5:
            self.npc5 = iv
            return None
        if k == 6:
            self.npc6 = iv
            return None
        if k == 2:
            self.npc2 = iv
            return None
        return L.S[f"npc{k}"], L.OP_SET

    def per_engine(self, ev: Event, name: str, k: int, v: object):
        fv = float(v)  # type: ignore[arg-type]
        if name == "iwdf":
            if k == 1 and int(fv) != 2:
                raise self.fail(
                    ev,
                    f"iwdf(1) = {fv:g}: only iwdf = 2 (flow = vacuum thrust / ispv) is supported",
                )
            return None
        if k != 1:
            if name in ("diamp", "iengmf") and fv != 0.0:
                what = "parachute" if name == "diamp" else "engine"
                raise self.fail(ev, f"{name}({k}) = {fv:g}: only {what} 1 is modelled")
            return None
        if name == "diamp":
            return L.S_DIAMP1, L.OP_SET_DIAMP
        return L.S[f"{name}1"], L.OP_SET

    # --- tables ----------------------------------------------------------------------
    def table(self, ev: Event, table: Table) -> tuple[int, int]:
        role = table.name.lower()
        if role not in L.TABLE_ROLES:
            raise self.fail(
                ev,
                f"table {table.name!r} is not used by the engine "
                f"(known: {', '.join(L.TABLE_ROLES)})",
            )
        allowed = L.ROLE_STAGE.get(role, L.STAGE_AIR)
        codes = []
        for var in (table.x_var, table.y_var)[: table.ndim]:
            name = L.OUTPUT_ALIASES.get(str(var).lower(), str(var).lower())
            if name not in allowed:
                raise self.fail(
                    ev,
                    f"table {role}: independent variable {var!r} cannot be "
                    f"used here (allowed: {', '.join(sorted(allowed))})",
                )
            codes.append(L.OUTPUT_NAMES.index(name))
            if name in L.ANGLE_OUTPUTS:
                self.s0[L.S_NEEDANG] = 1.0
        for axis in (table.x, table.y)[: table.ndim]:
            if any(b <= a for a, b in zip(axis, axis[1:], strict=False)):
                raise self.fail(ev, f"table {role}: breakpoints must increase: {axis}")
        flat = (
            [float(v) for v in table.values]
            if table.ndim < 2
            else [float(v) for row in table.values for v in row]
        )
        ident = (table.ndim, tuple(codes), tuple(table.x), tuple(table.y), tuple(flat))
        if ident not in self.table_ids:
            xoff = len(self.px)
            self.px.extend(float(v) for v in table.x)
            yoff = len(self.px)
            self.px.extend(float(v) for v in table.y)
            voff = len(self.pv)
            self.pv.extend(flat)
            xc = codes[0] if codes else 0
            yc = codes[1] if len(codes) > 1 else 0
            self.hdr.append([table.ndim, xc, yc, xoff, len(table.x), yoff, len(table.y), voff])
            self.table_ids[ident] = len(self.hdr) - 1
        return L.TABLE_ROLES.index(role), self.table_ids[ident]

    def multipliers(self, ev: Event) -> list[tuple[int, int, int]]:
        out = []
        for name, v in ev.multipliers.items():
            if name not in _MULTIPLIERS:
                self.ignored.add(name)
                continue
            out.append((L.S[name], L.OP_SET, self.column((ev.number, name, None), float(v))))
        return out

    # --- the whole deck ------------------------------------------------------------------
    def run(self) -> FlightProgram:
        deck = self.deck
        if not deck.events:
            raise MplcliError(f"{deck.path}: the deck has no events")
        n = len(deck.events)
        kind = np.zeros(n, np.int64)
        crit = np.full(n, -1, np.int64)
        vcol = np.full(n, -1, np.int64)
        final = np.zeros(n, np.int64)
        number = np.zeros(n)
        reset = np.zeros((n, L.NCH), np.int64)
        first_inputs = dict(deck.search)
        first_inputs.update(deck.events[0].inputs)
        fesn = first_inputs.get("fesn")
        infos = []
        for e, ev in enumerate(deck.events):
            kind[e] = 0 if ev.is_primary else 1
            number[e] = ev.number
            if e > 0:
                name = str(ev.criterion or "").lower()
                name = L.OUTPUT_ALIASES.get(name, name)
                if name not in L.OUTPUT_NAMES:
                    raise self.fail(
                        ev,
                        f"criterion {ev.criterion!r} is not an output the "
                        f"engine computes (known: {', '.join(L.OUTPUT_NAMES)})",
                    )
                if ev.value is None:
                    raise self.fail(ev, "the event has a criterion but no value")
                crit[e] = L.OUTPUT_NAMES.index(name)
                vcol[e] = self.column((ev.number, "value", None), float(ev.value))
            is_final = (
                ev.endprb
                or ev.endjob
                or (isinstance(fesn, (int, float)) and float(fesn) == ev.number)
            )
            final[e] = int(bool(is_final))
            inputs = first_inputs if e == 0 else ev.inputs
            self.asg.append(self.inputs(e, ev, inputs) + self.multipliers(ev))
            installed = [self.table(ev, t) for t in ev.tables.values()]
            self.tas.append([x for x in installed if x is not None])
            if e > 0:
                reset[e] = _resets(ev)
            infos.append(EventInfo(ev.number, ev.label, int(kind[e]),
                                   None if e == 0 else L.OUTPUT_NAMES[crit[e]],
                                   ev.value, bool(final[e])))  # fmt: skip
        if not final.any():
            final[-1] = 1
            infos[-1] = replace(infos[-1], final=True)
        atmos = self.atmos or ("tables" if self.npc5 == 6 else "none")
        weight = first_inputs.get("wgtsg", 0.0)
        if not isinstance(weight, (int, float)) or weight <= 0.0:
            raise MplcliError(
                f"{deck.path}: the first event must set wgtsg, the vehicle's "
                "weight in newtons (mass = wgtsg / go)"
            )
        self.s0[L.S_ATMOS] = float(L.ATMOS_CODES[atmos])
        method, rtol = L.INTEGRATORS[self.npc2]
        self.s0[L.S_NPC2] = 2.0 if method == "dp54" else 1.0
        self.s0[L.S_RTOL] = rtol
        if atmos == "tables":
            roles = {L.TABLE_ROLES[r] for row in self.tas for r, _ in row}
            missing = {"prest", "atemt"} - roles
            if missing:
                raise MplcliError(
                    f"{deck.path}: the table atmosphere (npc(5) = 6) needs the "
                    f"tables {', '.join(sorted(missing))}"
                )
        self.ground(first_inputs)
        arrays = self.arrays(kind, crit, vcol, final, number, reset)
        digest = _digest(arrays, self.keys)
        keys = tuple(self.keys)
        if len(set(keys)) != len(keys):
            dup = next(k for k in keys if keys.count(k) > 1)
            raise MplcliError(f"{deck.path}: {format_key(dup)} is set twice")
        return FlightProgram(
            deck_path=deck.path,
            deck_sha256=deck.sha256,
            events=tuple(infos),
            keys=keys,
            values=_frozen(np.array(self.values, dtype=float)),
            arrays=MappingProxyType(arrays),
            structure_digest=digest,
            ignored=tuple(sorted(self.ignored)),
            column=MappingProxyType({k: i for i, k in enumerate(keys)}),
        )

    def ground(self, first_inputs: Mapping) -> None:
        """Load the terrain the deck names (see :mod:`.ground`) into the settings and, for
        a grid, the end of the pool."""
        if self.terrain is None:
            return  # the default flat ground at altref: the settings' zeros say so
        ev, text = self.terrain
        loc = ev.input_locs.get("terrain")
        base = Path(loc.file).parent if loc is not None else Path(self.deck.path).parent
        re, rp = (first_inputs.get(k, VARIABLES[k].default) for k in ("re", "rp"))
        try:
            spec = parse_terrain(text, base)
            terrain = load_terrain(spec, float(re), float(rp))
            slots, floats = pack_terrain(terrain, len(self.px) + len(self.pv))
        except MplcliError as exc:
            message = f"terrain = {text!r}: {exc}"
            if loc is not None:
                raise DeckError([Diagnostic(loc, message)]) from None
            raise self.fail(ev, message) from None
        for slot, value in slots.items():
            self.s0[slot] = value
        self.pool_tail = floats

    def pool(self) -> np.ndarray:
        """The table breakpoints, the table values, then any terrain grid."""
        tables = np.array(self.px + self.pv, dtype=float)
        return np.concatenate([tables, self.pool_tail]) if self.pool_tail.size else tables

    def arrays(self, kind, crit, vcol, final, number, reset) -> dict[str, np.ndarray]:
        def csr(rows: list[list[tuple]], width: int) -> tuple[np.ndarray, list[np.ndarray]]:
            ptr = np.zeros(len(rows) + 1, np.int64)
            flat: list[tuple] = []
            for i, row in enumerate(rows):
                flat.extend(row)
                ptr[i + 1] = len(flat)
            cols = [np.array([r[c] for r in flat], dtype=np.int64) for c in range(width)]
            return ptr, cols

        asg_ptr, (asg_slot, asg_op, asg_vcol) = csr(self.asg, 3)
        tas_ptr, (tas_role, tas_tid) = csr(self.tas, 2)
        hdr = np.array(self.hdr, dtype=np.int64).reshape(-1, L.NH)
        hdr[:, L.H_VOFF] += len(self.px)  # one pool: breakpoints, then values
        arrays = {
            "ev_kind": kind, "ev_crit": crit, "ev_vcol": vcol, "ev_final": final,
            "ev_number": number, "ev_reset": reset, "asg_ptr": asg_ptr, "asg_slot": asg_slot,
            "asg_op": asg_op, "asg_vcol": asg_vcol, "tas_ptr": tas_ptr, "tas_role": tas_role,
            "tas_tid": tas_tid, "hdr": hdr, "pool": self.pool(),
            "s0": self.s0,
        }  # fmt: skip
        return {k: _frozen(np.ascontiguousarray(v)) for k, v in arrays.items()}


#: Order of the structure arrays in the kernel's signature.
KERNEL_ARRAYS = (
    "ev_kind", "ev_crit", "ev_vcol", "ev_final", "ev_number", "ev_reset",
    "asg_ptr", "asg_slot", "asg_op", "asg_vcol", "tas_ptr", "tas_role", "tas_tid",
    "hdr", "pool", "s0",
)  # fmt: skip


def _iguid1(ev: Event) -> object:
    iguid = ev.inputs.get("iguid", {})
    return iguid.get(1) if isinstance(iguid, Mapping) else iguid


def _resets(ev: Event) -> list[int]:
    """Per channel, 1 if ``ev`` re-sets the steering polynomial (see the module docstring)."""
    iguid = ev.inputs.get("iguid", {})
    flags = iguid if isinstance(iguid, Mapping) else {}
    out = [0] * L.NCH
    for name, ch in _COEFFS.items():
        coef_set = name in ev.inputs
        slot = L.CHANNEL_FLAGS[ch]
        flag = None if slot < 0 else flags.get(slot)
        if flag == 1:
            out[ch] = 1
        elif flag == 0:
            out[ch] = 0
        else:
            out[ch] = int(coef_set)
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _digest(arrays: Mapping[str, np.ndarray], keys: list[Key]) -> str:
    h = hashlib.sha256()
    for name in KERNEL_ARRAYS:
        h.update(name.encode())
        h.update(np.ascontiguousarray(arrays[name]).tobytes())
    h.update(repr(keys).encode())
    return h.hexdigest()


def with_integrator(program: FlightProgram, code: int, rtol: float | None = None) -> FlightProgram:
    """``program`` flown with the integration method of ``npc(2) = code`` (see
    :data:`.layout.INTEGRATORS`), at relative tolerance ``rtol`` if given (the code's
    otherwise). The structure digest changes with it."""
    if code not in L.INTEGRATORS:
        raise MplcliError(f"npc(2) = {code} is not an integration method: {sorted(L.INTEGRATORS)}")
    method, default = L.INTEGRATORS[code]
    s0 = np.array(program.arrays["s0"])
    s0[L.S_NPC2] = 2.0 if method == "dp54" else 1.0
    s0[L.S_RTOL] = default if rtol is None else float(rtol)
    arrays = dict(program.arrays)
    arrays["s0"] = _frozen(s0)
    return replace(program, arrays=MappingProxyType(arrays),
                   structure_digest=_digest(arrays, list(program.keys)))  # fmt: skip


def compile_deck(deck: Deck) -> FlightProgram:
    """Compile ``deck`` into a :class:`FlightProgram`.

    Raises
    ------
    MplcliError
        For inputs the engine cannot honour (unsupported flags, unknown criteria or tables,
        planet or initial-state inputs after the first event), naming the event.
    """
    return _Compiler(deck).run()
