"""The POST-style deck language: text -> typed, immutable :class:`Deck`."""

from mplcli.deck.model import PRIMARY, SECONDARY, Deck, Event, Table
from mplcli.deck.overrides import with_overrides
from mplcli.deck.parser import load_deck, parse_text

__all__ = [
    "PRIMARY",
    "SECONDARY",
    "Deck",
    "Event",
    "Table",
    "load_deck",
    "parse_text",
    "with_overrides",
]
