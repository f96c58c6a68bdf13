"""Deck text -> :class:`~mplcli.deck.model.Deck`: the entry points of the deck language."""

from __future__ import annotations

from pathlib import Path

from mplcli.deck.build import build_deck
from mplcli.deck.lexer import tokenize
from mplcli.deck.model import Deck
from mplcli.deck.source import read_source
from mplcli.deck.syntax import parse_blocks
from mplcli.errors import DeckError, Diagnostic


def _parse(path: str | Path, text: str | None, allow_unknown: bool) -> Deck:
    source = read_source(path, text)
    diagnostics: list[Diagnostic] = list(source.diagnostics)
    tokens = list(tokenize(source.lines, diagnostics))
    blocks = parse_blocks(tokens, diagnostics)
    deck = build_deck(blocks, str(path), source.sha256, source.files, diagnostics, allow_unknown)
    errors = [d for d in diagnostics if d.severity == "error"]
    if errors:
        errors.sort(key=lambda d: (d.loc.file != str(path), d.loc.file, d.loc.line, d.loc.col))
        raise DeckError(errors)
    return deck


def load_deck(path: str | Path, allow_unknown: bool = False) -> Deck:
    """Parse and validate the deck in ``path`` (includes resolved relative to it).

    Raises
    ------
    DeckError
        Listing every problem found, each naming ``file:line:col``.
    """
    return _parse(path, None, allow_unknown)


def parse_text(text: str, path: str | Path = "<string>", allow_unknown: bool = False) -> Deck:
    """Parse deck ``text`` as if read from ``path`` (includes resolve relative to ``path``)."""
    return _parse(path, text, allow_unknown)
