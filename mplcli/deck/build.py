"""Deck semantics: blocks of raw assignments -> a validated :class:`~mplcli.deck.model.Deck`.

Checks every name and value against the registry, builds tables and events, and collects
every problem (it does not stop at the first) as a :class:`~mplcli.errors.Diagnostic`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from mplcli.deck.lexer import INVALID, NUMBER, STRING, Token
from mplcli.deck.model import (
    PRIMARY,
    Deck,
    Event,
    InputValue,
    Scalar,
    Table,
    event_label,
    frozen_map,
)
from mplcli.deck.registry import (
    MULTIPLIERS,
    OUTPUT_NAMES,
    SEARCH_NAMES,
    TABLES,
    VARIABLES,
    suggest,
)
from mplcli.deck.search import check_search
from mplcli.deck.syntax import Block, RawAssignment
from mplcli.deck.variables import INT, REAL, Var
from mplcli.deck.variables import STRING as STRING_TYPE
from mplcli.environment.terrain.spec import parse_terrain
from mplcli.errors import Diagnostic, MplcliError, SourceLoc

EVENT_KEYS = {"event", "critr", "value", "endphs", "endprb", "endjob"}
TABLE_FLAGS = {1: 3, 2: 8}  # flags after the counts, as in POST's sample decks


@dataclass
class _EventDraft:
    number: float
    kind: int
    loc: SourceLoc
    criterion: str | None = None
    value: float | None = None
    inputs: dict[str, InputValue] = field(default_factory=dict)
    input_locs: dict[str, SourceLoc] = field(default_factory=dict)
    tables: dict[str, Table] = field(default_factory=dict)
    multipliers: dict[str, float] = field(default_factory=dict)
    endphs: bool = False
    endprb: bool = False
    endjob: bool = False
    criterion_reported: bool = False  # an invalid critr was already reported

    def freeze(self) -> Event:
        inputs = {k: (frozen_map(v) if isinstance(v, dict) else v) for k, v in self.inputs.items()}
        return Event(
            number=self.number,
            kind=self.kind,
            criterion=self.criterion,
            value=self.value,
            inputs=frozen_map(inputs),
            tables=frozen_map(self.tables),
            multipliers=frozen_map(self.multipliers),
            endphs=self.endphs,
            endprb=self.endprb,
            endjob=self.endjob,
            loc=self.loc,
            input_locs=frozen_map(self.input_locs),
        )


class _Builder:
    def __init__(self, diagnostics: list[Diagnostic], allow_unknown: bool) -> None:
        self.diagnostics = diagnostics
        self.allow_unknown = allow_unknown
        self.search: dict[str, InputValue] = {}
        self.search_locs: dict[tuple[str, int | None], SourceLoc] = {}
        self.events: list[_EventDraft] = []

    def error(self, loc: SourceLoc, message: str) -> None:
        self.diagnostics.append(Diagnostic(loc, message))

    def warn(self, loc: SourceLoc, message: str) -> None:
        self.diagnostics.append(Diagnostic(loc, message, severity="warning"))

    # -- values -------------------------------------------------------------------------
    def convert(self, var: Var, tok: Token) -> Scalar | None:
        if var.type == STRING_TYPE:
            if tok.kind != STRING:
                self.error(
                    tok.loc,
                    f"{var.name!r} takes a string ('text' or nHtext), found {tok.describe()}",
                )
                return None
            return str(tok.value)
        if tok.kind != NUMBER:
            self.error(tok.loc, f"{var.name!r} takes a number, found {tok.describe()}")
            return None
        number = tok.value
        assert isinstance(number, int | float)
        if var.type == INT:
            if float(number) != int(number):
                self.error(tok.loc, f"{var.name!r} takes an integer, found {tok.raw!r}")
                return None
            return int(number)
        return float(number)

    def assign(
        self, target: dict[str, InputValue], locs: dict[str, SourceLoc] | None, a: RawAssignment
    ) -> None:
        var = VARIABLES.get(a.name)
        if var is None or not var.settable:
            self.unknown(a)
            return
        converted = [self.convert(var, tok) for tok in a.values]
        if any(v is None for v in converted):
            return
        values: list[Scalar] = [v for v in converted if v is not None]
        if not var.is_array:
            if a.index is not None and a.index != 1:
                self.error(
                    a.loc,
                    f"{var.name!r} is a scalar: it takes no index ({var.name}({a.index}) given)",
                )
                return
            if len(values) != 1:
                self.error(a.loc, f"{var.name!r} takes one value, found {len(values)}")
                return
            target[var.name] = values[0]
            if var.name == "terrain":
                self.check_terrain(a.values[0].loc, str(values[0]))
        else:
            start = 1 if a.index is None else a.index
            last = start + len(values) - 1
            if start < 1 or last > var.size:
                shown = (
                    f"{var.name}({start})" if len(values) == 1 else (f"{var.name}({start}..{last})")
                )
                self.error(
                    a.loc, f"index out of range: {shown}; {var.name!r} has elements 1..{var.size}"
                )
                return
            existing = target.get(var.name)
            elements = dict(existing) if isinstance(existing, dict) else {}
            elements.update({start + i: v for i, v in enumerate(values)})
            target[var.name] = elements
        if locs is not None:
            locs[var.name] = a.loc

    def check_terrain(self, loc: SourceLoc, text: str) -> None:
        """The terrain input's form, and that the file it names exists (relative to the
        deck file that sets it); the engine loads it (:mod:`mplcli.environment.terrain.spec`)."""
        try:
            parse_terrain(text, Path(loc.file).parent)
        except MplcliError as exc:
            self.error(loc, f"terrain = {text!r}: {exc}")

    def unknown(self, a: RawAssignment) -> None:
        var = VARIABLES.get(a.name)
        if var is not None:
            self.error(a.loc, f"{a.name!r} is an output variable; a deck cannot set it")
            return
        message = f"unknown variable {a.name!r}{suggest(a.name)}"
        if self.allow_unknown:
            self.warn(a.loc, message + "; ignored (--allow-unknown)")
        else:
            self.error(a.loc, message)

    def scalar(self, a: RawAssignment, kind: str) -> float | str | None:
        if len(a.values) != 1 or a.index is not None:
            self.error(a.loc, f"{a.name!r} takes one value, found {len(a.values)}")
            return None
        tok = a.values[0]
        if kind == STRING_TYPE:
            if tok.kind != STRING:
                self.error(
                    tok.loc,
                    f"{a.name!r} takes a name in quotes or Hollerith "
                    f"('tdurp' or 5HTDURP), found {tok.describe()}",
                )
                return None
            return str(tok.value).strip().lower()
        if tok.kind != NUMBER:
            self.error(tok.loc, f"{a.name!r} takes a number, found {tok.describe()}")
            return None
        return float(tok.value)

    # -- blocks -------------------------------------------------------------------------
    def block(self, block: Block) -> None:
        if block.name == "search":
            for a in block.assignments:
                if any(t.kind == INVALID for t in a.values):
                    continue
                if a.name in EVENT_KEYS:
                    self.error(a.loc, f"{a.name!r} belongs in a $gendat block, not $search")
                else:
                    self.assign(self.search, None, a)
                    self.search_locs.setdefault((a.name, None), a.loc)
                    start = 1 if a.index is None else a.index
                    for i, tok in enumerate(a.values):
                        self.search_locs[(a.name, start + i)] = tok.loc
            return
        if block.name == "gendat":
            self.gendat(block)
            return
        if block.name not in ("tblmlt", "tab", "stab"):
            return  # unknown block: already reported by the syntax pass
        if not self.events:
            self.error(
                block.loc,
                f"${block.name} block before the first $gendat: tables and "
                "multipliers belong to an event",
            )
            return
        event = self.events[-1]
        for a in block.assignments:
            if any(t.kind == INVALID for t in a.values):
                continue
            if a.name == "table" and block.name in ("tab", "stab"):
                table = self.table(a)
                if table is not None:
                    if table.name in event.tables:
                        self.warn(
                            a.loc,
                            f"table {table.name!r} is defined again in event "
                            f"{event_label(event.number)}; this later definition is used",
                        )
                    event.tables[table.name] = table
            elif block.name == "tblmlt" and a.name in MULTIPLIERS:
                v = self.scalar(a, REAL)
                if isinstance(v, float):
                    event.multipliers[a.name] = v
            else:
                self.event_item(event, a)

    def gendat(self, block: Block) -> None:
        items = block.assignments
        if not items or items[0].name != "event":
            where = items[0].loc if items else block.loc
            self.error(
                where,
                "a $gendat block must begin with event = N, kind (kind 0 primary, 1 secondary)",
            )
            return
        head = items[0]
        if any(t.kind == INVALID for t in head.values):
            return
        nums = [t for t in head.values if t.kind == NUMBER]
        if len(nums) != len(head.values) or not 1 <= len(nums) <= 2 or head.index is not None:
            self.error(head.loc, "expected event = N or event = N, kind with numbers")
            return
        number = float(nums[0].value)
        kind = int(nums[1].value) if len(nums) == 2 else PRIMARY
        if len(nums) == 2 and float(nums[1].value) not in (0.0, 1.0):
            self.error(
                nums[1].loc,
                f"event kind must be 0 (primary) or 1 (secondary), found {nums[1].raw!r}",
            )
            return
        if self.events and number <= self.events[-1].number:
            self.error(
                head.loc,
                f"event {event_label(number)} follows event "
                f"{event_label(self.events[-1].number)}: events must appear in ascending "
                "order of number",
            )
        event = _EventDraft(number, kind, head.loc)
        self.events.append(event)
        for a in items[1:]:
            self.event_item(event, a)

    def event_item(self, event: _EventDraft, a: RawAssignment) -> None:
        if any(t.kind == INVALID for t in a.values):  # reported by the lexer already
            event.criterion_reported |= a.name == "critr"
            return
        if a.name == "event":
            self.error(a.loc, "event = ... must open its own $gendat block")
        elif a.name == "critr":
            crit = self.scalar(a, STRING_TYPE)
            event.criterion_reported = crit is None
            if isinstance(crit, str):
                if crit not in OUTPUT_NAMES:
                    event.criterion_reported = True
                    self.error(
                        a.values[0].loc,
                        f"unknown criterion {crit!r}: expected an "
                        f"output variable{suggest(crit, sorted(OUTPUT_NAMES))}",
                    )
                else:
                    event.criterion = crit
        elif a.name == "value":
            v = self.scalar(a, REAL)
            if isinstance(v, float):
                event.value = v
        elif a.name in ("endphs", "endprb", "endjob"):
            v = self.scalar(a, REAL)
            if isinstance(v, float):
                setattr(event, a.name, v != 0.0)
        elif a.name == "table":
            self.error(a.loc, "table = ... belongs in a $tab or $stab block")
        elif a.name in MULTIPLIERS:
            self.error(a.loc, f"{a.name!r} is a table multiplier: set it in a $tblmlt block")
        elif a.name in SEARCH_NAMES:
            self.error(a.loc, f"{a.name!r} is a search input: set it in the $search block")
        else:
            self.assign(event.inputs, event.input_locs, a)

    # -- tables -------------------------------------------------------------------------
    def table(self, a: RawAssignment) -> Table | None:
        vals = a.values
        if len(vals) < 2 or vals[0].kind != STRING or vals[1].kind != NUMBER:
            self.error(a.loc, "expected table = 'name', ndim, ... (ndim 0, 1 or 2)")
            return None
        name = str(vals[0].value).strip().lower()
        if name not in TABLES:
            self.error(vals[0].loc, f"unknown table {name!r}{suggest(name, sorted(TABLES))}")
            return None
        ndim = vals[1].value
        if ndim not in (0, 1, 2):
            self.error(
                vals[1].loc, f"table {name!r}: dimension must be 0, 1 or 2, found {vals[1].raw!r}"
            )
            return None
        if ndim == 0:
            return self.table0(a, name)
        nvars = int(ndim)
        names = vals[2 : 2 + nvars]
        if len(names) < nvars or any(t.kind != STRING for t in names):
            self.error(
                a.loc,
                f"table {name!r}: expected {nvars} independent variable "
                "name(s) in quotes after the dimension",
            )
            return None
        ind = [str(t.value).strip().lower() for t in names]
        for t, v in zip(names, ind, strict=True):
            if v not in OUTPUT_NAMES:
                self.error(
                    t.loc,
                    f"table {name!r}: unknown independent variable {v!r}"
                    f"{suggest(v, sorted(OUTPUT_NAMES))}",
                )
                return None
        rest = vals[2 + nvars :]
        bad = [t for t in rest if t.kind != NUMBER]
        if bad:
            self.error(bad[0].loc, f"table {name!r}: expected numbers, found {bad[0].describe()}")
            return None
        nums = [float(t.value) for t in rest]
        if nvars == 1:
            return self.table1(a, name, ind[0], rest, nums)
        return self.table2(a, name, ind, rest, nums)

    def table0(self, a: RawAssignment, name: str) -> Table | None:
        rest = a.values[2:]
        if len(rest) != 1 or rest[0].kind != NUMBER:
            self.error(
                a.loc,
                f"table {name!r}: a constant table is table = '{name}', 0, "
                f"value; found {len(rest)} value(s) after the 0",
            )
            return None
        return Table(name, 0, None, None, (), (), (float(rest[0].value),), (), a.loc)

    def count(self, tok: Token, what: str, name: str) -> int | None:
        v = tok.value
        if not isinstance(v, int) or v < 1:
            self.error(
                tok.loc, f"table {name!r}: {what} must be a positive integer, found {tok.raw!r}"
            )
            return None
        return v

    def table1(
        self, a: RawAssignment, name: str, xvar: str, rest: list[Token], nums: list[float]
    ) -> Table | None:
        if not rest:
            self.error(a.loc, f"table {name!r}: expected the number of points after {xvar!r}")
            return None
        n = self.count(rest[0], "the number of points", name)
        if n is None:
            return None
        nflags = TABLE_FLAGS[1]
        want = 1 + nflags + 2 * n
        if len(nums) != want:
            self.error(
                a.loc,
                f"table {name!r}: expected {n} points, {nflags} flags and {n} "
                f"({xvar}, value) pairs = {want} numbers after {xvar!r}, found "
                f"{len(nums)}",
            )
            return None
        flags = tuple(int(f) for f in nums[1 : 1 + nflags])
        pairs = nums[1 + nflags :]
        x, y = tuple(pairs[0::2]), tuple(pairs[1::2])
        if not self.increasing(a, name, xvar, x):
            return None
        return Table(name, 1, xvar, None, x, (), y, flags, a.loc)

    def table2(
        self, a: RawAssignment, name: str, ind: list[str], rest: list[Token], nums: list[float]
    ) -> Table | None:
        if len(rest) < 2:
            self.error(
                a.loc, f"table {name!r}: expected the point counts for {ind[0]!r} and {ind[1]!r}"
            )
            return None
        n1 = self.count(rest[0], f"the number of {ind[0]} points", name)
        n2 = self.count(rest[1], f"the number of {ind[1]} values", name)
        if n1 is None or n2 is None:
            return None
        nflags = TABLE_FLAGS[2]
        row = 1 + 2 * n1
        want = 2 + nflags + n2 * row
        if len(nums) != want:
            self.error(
                a.loc,
                f"table {name!r}: expected 2 counts, {nflags} flags, then "
                f"{n2} rows of ({ind[1]} value + {n1} ({ind[0]}, value) pairs) = "
                f"{want} numbers, found {len(nums)}",
            )
            return None
        flags = tuple(int(f) for f in nums[2 : 2 + nflags])
        body = nums[2 + nflags :]
        y: list[float] = []
        rows: list[tuple[float, ...]] = []
        grid: tuple[float, ...] | None = None
        for j in range(n2):
            chunk = body[j * row : (j + 1) * row]
            y.append(chunk[0])
            xs, vs = tuple(chunk[1::2]), tuple(chunk[2::2])
            if grid is None:
                grid = xs
                if not self.increasing(a, name, ind[0], xs):
                    return None
            elif xs != grid:
                self.error(
                    a.loc,
                    f"table {name!r}: row {j + 1} ({ind[1]} = {chunk[0]:g}) "
                    f"uses other {ind[0]} points than row 1; every row must share "
                    "one grid",
                )
                return None
            rows.append(vs)
        if not self.increasing(a, name, ind[1], tuple(y)):
            return None
        assert grid is not None
        return Table(name, 2, ind[0], ind[1], grid, tuple(y), tuple(rows), flags, a.loc)

    def increasing(self, a: RawAssignment, name: str, var: str, xs: tuple[float, ...]) -> bool:
        for i in range(1, len(xs)):
            if xs[i] <= xs[i - 1]:
                self.error(
                    a.loc,
                    f"table {name!r}: {var} values must increase, but "
                    f"{xs[i]:g} follows {xs[i - 1]:g}",
                )
                return False
        return True

    # -- whole deck ---------------------------------------------------------------------
    def finish(self, path: str, sha256: str, files: list[str]) -> Deck:
        first_loc = SourceLoc(path, 1, 1)
        if not self.events:
            self.error(first_loc, "the deck has no $gendat block: expected at least one event")
        for i, ev in enumerate(self.events):
            if i == 0:
                continue
            if ev.criterion is None and not ev.criterion_reported:
                self.error(
                    ev.loc,
                    f"event {event_label(ev.number)} has no criterion: expected "
                    "critr = 'name' and value = x",
                )
            elif ev.value is None and ev.criterion is not None:
                self.error(
                    ev.loc,
                    f"event {event_label(ev.number)} has critr = {ev.criterion!r} but no value = x",
                )
        fesn = self.search.get("fesn")
        for ev in self.events:
            fesn = ev.inputs.get("fesn", fesn)
        if (
            isinstance(fesn, float)
            and self.events
            and not any(ev.number == fesn for ev in self.events)
        ):
            where = self.events[0].loc
            self.error(
                where,
                f"fesn = {event_label(fesn)} names no event in the deck (events: "
                + ", ".join(event_label(e.number) for e in self.events)
                + ")",
            )
        if self.events:

            def search_loc(name: str, index: int | None) -> SourceLoc:
                return (
                    self.search_locs.get((name, index))
                    or self.search_locs.get((name, None))
                    or self.search_locs.get(("srchm", None))
                    or first_loc
                )

            self.diagnostics.extend(check_search(self.search, self.events, search_loc))
        if self.events and not any(ev.endprb or ev.endjob for ev in self.events):
            self.warn(
                self.events[-1].loc,
                "no event sets endprb or endjob; the run ends after the last event",
            )
        warnings = tuple(d.format() for d in self.diagnostics if d.severity == "warning")
        return Deck(
            path=path,
            sha256=sha256,
            search=frozen_map(self.search),
            events=tuple(ev.freeze() for ev in self.events),
            includes=tuple(files[1:]),
            warnings=warnings,
        )


def build_deck(
    blocks: list[Block],
    path: str,
    sha256: str,
    files: list[str],
    diagnostics: list[Diagnostic],
    allow_unknown: bool = False,
) -> Deck:
    """Validate ``blocks`` and build the deck; problems are appended to ``diagnostics``."""
    builder = _Builder(diagnostics, allow_unknown)
    for block in blocks:
        builder.block(block)
    return builder.finish(path, sha256, files)
