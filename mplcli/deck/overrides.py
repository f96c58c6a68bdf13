"""``--set`` overrides: change a parsed deck's inputs without editing its text.

Each override is ``name=value`` (the first event), ``name(i)=v1,v2`` (array elements from
``i``), or ``name@N=value`` (event ``N``). ``value@N=x`` and ``critr@N='name'`` change an
event's criterion. A table multiplier (``cdm@25=1.03``) sets it as the event's ``$tblmlt``
block would, and ``table@N='vwut', 1, 'gdalt', 2, 1, 1, 1, 0., 1., 9000., 2.`` installs (or
replaces) a table at event ``N`` as its ``$tab`` block would. Values use deck syntax
(``1.5``, ``'tdurp'``, ``0.0d0``) and are checked against the registry like the deck's own.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace

from mplcli.deck.build import _Builder, _EventDraft
from mplcli.deck.lexer import tokenize
from mplcli.deck.model import Deck, Event, InputValue, frozen_map
from mplcli.deck.registry import MULTIPLIERS
from mplcli.deck.search import check_search
from mplcli.deck.source import Line
from mplcli.deck.syntax import Block, _Parser
from mplcli.errors import Diagnostic, MplcliError, SourceLoc

_TARGET = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*(\(\s*\d+\s*\))?\s*(?:@\s*([-+.\w]+))?\s*=")


def parse_override(text: str) -> tuple[str, float | None]:
    """Split ``name(i)@N=value`` into (``name(i)=value``, N or None)."""
    match = _TARGET.match(text)
    if not match:
        raise MplcliError(f"--set {text!r}: expected name=value, name(i)=value or name@EVENT=value")
    event = match.group(3)
    number: float | None = None
    if event is not None:
        try:
            number = float(event)
        except ValueError:
            raise MplcliError(f"--set {text!r}: {event!r} is not an event number") from None
    assignment = match.group(1) + (match.group(2) or "") + text[match.end() - 1 :]
    return assignment, number


def with_overrides(deck: Deck, overrides: Iterable[str] | Mapping[str, str]) -> Deck:
    """A copy of ``deck`` with the ``--set`` overrides applied, in order.

    Raises
    ------
    MplcliError
        For an override that names an unknown variable or event, or has a bad value.
    """
    items = (
        [f"{k}={v}" for k, v in overrides.items()]
        if isinstance(overrides, Mapping)
        else list(overrides)
    )
    events = list(deck.events)
    for text in items:
        assignment, number = parse_override(text)
        index = 0
        if number is not None:
            matches = [i for i, ev in enumerate(events) if ev.number == number]
            if not matches:
                labels = ", ".join(ev.label for ev in events)
                raise MplcliError(
                    f"--set {text!r}: the deck has no event {number:g} (events: {labels})"
                )
            index = matches[0]
        events[index] = _apply(events[index], assignment, text)
    return replace(deck, events=tuple(events))


def _apply(event: Event, assignment: str, text: str) -> Event:
    diagnostics: list[Diagnostic] = []
    here = SourceLoc("--set", 1, 1, assignment)
    tokens = list(tokenize([Line("--set", 1, assignment)], diagnostics))
    block = Block("gendat", here)
    parser = _Parser(tokens, diagnostics)
    if tokens:
        parser.assignment(block)
        extra = parser.peek()
        if extra is not None:
            diagnostics.append(Diagnostic(extra.loc, "unexpected text after the value"))
    builder = _Builder(diagnostics, allow_unknown=False)
    draft = _EventDraft(event.number, event.kind, event.loc or here)
    draft.criterion, draft.value = event.criterion, event.value
    inputs: dict[str, InputValue] = {
        k: (dict(v) if isinstance(v, Mapping) else v) for k, v in event.inputs.items()
    }
    draft.inputs = inputs
    draft.tables = dict(event.tables)
    draft.multipliers = dict(event.multipliers)
    builder.events.append(draft)
    for a in block.assignments:
        if a.name == "table" or a.name in MULTIPLIERS:
            # as the event's $tab / $tblmlt block would (a redefined table replaces the old)
            builder.block(Block("tab" if a.name == "table" else "tblmlt", here, [a]))
        else:
            builder.event_item(draft, a)
    errors = [d for d in diagnostics if d.severity == "error"]
    if errors:
        raise MplcliError(f"--set {text!r}: " + "; ".join(d.message for d in errors))
    frozen = {k: (frozen_map(v) if isinstance(v, dict) else v) for k, v in draft.inputs.items()}
    return replace(
        event,
        inputs=frozen_map(frozen),
        criterion=draft.criterion,
        value=draft.value,
        tables=frozen_map(draft.tables),
        multipliers=frozen_map(draft.multipliers),
        input_locs=frozen_map({**event.input_locs, **draft.input_locs}),
    )


def with_search_overrides(deck: Deck, items: Sequence[str]) -> Deck:
    """``deck`` with ``--set`` assignments to search-block names (``srchm=0``,
    ``u(2)=1.5``) applied to its ``$search`` block, which is checked again.

    Raises
    ------
    MplcliError
        For a malformed assignment or a search block that no longer checks.
    """
    search: dict[str, InputValue] = {
        k: (dict(v) if isinstance(v, Mapping) else v) for k, v in deck.search.items()
    }
    for text in items:
        diagnostics: list[Diagnostic] = []
        here = SourceLoc("--set", 1, 1, text)
        tokens = list(tokenize([Line("--set", 1, text)], diagnostics))
        block = Block("search", here)
        parser = _Parser(tokens, diagnostics)
        if tokens:
            parser.assignment(block)
            if parser.peek() is not None:
                diagnostics.append(Diagnostic(here, "unexpected text after the value"))
        builder = _Builder(diagnostics, allow_unknown=False)
        builder.search = search
        for a in block.assignments:
            builder.assign(search, None, a)
        errors = [d.message for d in diagnostics if d.severity == "error"]
        if errors:
            raise MplcliError(f"--set {text!r}: " + "; ".join(errors))
    problems = check_search(search, deck.events, lambda name, index: SourceLoc("--set", 1, 1))
    if problems:
        raise MplcliError("--set: " + "; ".join(d.message for d in problems))
    frozen = {k: (frozen_map(v) if isinstance(v, dict) else v) for k, v in search.items()}
    return replace(deck, search=frozen_map(frozen))
