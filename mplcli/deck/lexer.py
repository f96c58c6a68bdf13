"""Tokens of the deck language.

Numbers take every Fortran form (``1``, ``1.``, ``.5``, ``-1.5e-3``, ``0.0d0``); strings are
single- or double-quoted; Hollerith constants ``nHtext`` take exactly ``n`` characters, and
``0H`` takes the text between the next character and its repeat (``0h*title*``). A ``/``
outside a string starts a comment that runs to the end of the line. ``l$name``, ``p$name``
and ``$name`` open a block; a lone ``$`` closes it.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass

from mplcli.deck.source import Line
from mplcli.errors import Diagnostic, SourceLoc

OPEN, CLOSE, NAME, NUMBER, STRING, EQ, COMMA, LPAREN, RPAREN = (
    "block opener",
    "'$'",
    "name",
    "number",
    "string",
    "'='",
    "','",
    "'('",
    "')'",
)
#: A value that failed to lex; already reported, it stands in a value list so that one
#: typo gives one error, and the assignment holding it is dropped.
INVALID = "invalid value"

_OPEN = re.compile(r"[lLpP]?\$([A-Za-z][A-Za-z0-9_]*)")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_HOLLERITH = re.compile(r"(\d+)[hH]")
_NUMBER = re.compile(r"[+-]?(?:\d+\.\d*|\.\d+|\d+)(?:[eEdD][+-]?\d+)?")
_JUNK = re.compile(r"[\w.+-]*")
_PUNCT = {"=": EQ, ",": COMMA, "(": LPAREN, ")": RPAREN}


@dataclass(frozen=True)
class Token:
    """One token: its kind, its value, where it starts, and the text it was read from."""

    kind: str
    value: str | float | int
    loc: SourceLoc
    raw: str

    def describe(self) -> str:
        if self.kind == OPEN:
            return f"block opener {self.raw!r}"
        if self.kind in (NAME, STRING, NUMBER):
            return f"{self.kind} {self.raw!r}"
        return self.kind


def parse_number(text: str) -> float | int:
    """The value of a Fortran number literal (``0.0d0`` -> 0.0, ``7`` -> 7)."""
    if re.fullmatch(r"[+-]?\d+", text):
        return int(text)
    return float(text.replace("d", "e").replace("D", "e"))


def tokenize(lines: list[Line], diagnostics: list[Diagnostic]) -> Iterator[Token]:
    """Yield the tokens of ``lines``; lexical errors go to ``diagnostics`` and are skipped."""
    for line in lines:
        yield from _tokenize_line(line, diagnostics)


def _tokenize_line(line: Line, diagnostics: list[Diagnostic]) -> Iterator[Token]:
    text = line.text
    i, n = 0, len(text)

    def loc(col: int) -> SourceLoc:
        return SourceLoc(line.file, line.number, col + 1, text)

    while i < n:
        ch = text[i]
        if ch in " \t\r\f":
            i += 1
            continue
        if ch == "/":
            return  # comment to end of line
        if ch in _PUNCT:
            yield Token(_PUNCT[ch], ch, loc(i), ch)
            i += 1
            continue
        if ch == "$" or (ch in "lLpP" and text[i + 1 : i + 2] == "$"):
            match = _OPEN.match(text, i)
            if match:
                yield Token(OPEN, match.group(1).lower(), loc(i), match.group(0))
                i = match.end()
                continue
            if ch == "$":
                yield Token(CLOSE, "$", loc(i), "$")
                i += 1
                continue
        if ch in "'\"":
            end = text.find(ch, i + 1)
            if end < 0:
                diagnostics.append(
                    Diagnostic(loc(i), f"unterminated string: expected a closing {ch}")
                )
                yield Token(INVALID, text[i:], loc(i), text[i:])
                return
            yield Token(STRING, text[i + 1 : end], loc(i), text[i : end + 1])
            i = end + 1
            continue
        holl = _HOLLERITH.match(text, i)
        if holl:
            count = int(holl.group(1))
            start = holl.end()
            if count == 0:
                if start >= n:
                    diagnostics.append(
                        Diagnostic(loc(i), "0H Hollerith needs a delimiter, as in 0h*text*")
                    )
                    yield Token(INVALID, text[i:], loc(i), text[i:])
                    return
                delim = text[start]
                end = text.find(delim, start + 1)
                if end < 0:
                    diagnostics.append(
                        Diagnostic(loc(i), f"0H Hollerith: expected a closing {delim!r}")
                    )
                    yield Token(INVALID, text[i:], loc(i), text[i:])
                    return
                yield Token(STRING, text[start + 1 : end], loc(i), text[i : end + 1])
                i = end + 1
                continue
            body = text[start : start + count]
            if len(body) < count:
                diagnostics.append(
                    Diagnostic(
                        loc(i),
                        f"Hollerith {count}H needs {count} characters, "
                        f"found {len(body)} before the end of the line",
                    )
                )
                yield Token(INVALID, text[i:], loc(i), text[i:])
                return
            yield Token(STRING, body, loc(i), text[i : start + count])
            i = start + count
            continue
        num = _NUMBER.match(text, i)
        if num and (ch not in "+-" or num.end() > i + 1):
            end = num.end()
            if end < n and (text[end].isalnum() or text[end] in "._"):
                bad = text[i : _JUNK.match(text, i).end()]  # type: ignore[union-attr]
                diagnostics.append(
                    Diagnostic(
                        loc(i),
                        f"malformed number {bad!r}: expected a number such as 1, 1., .5, "
                        f"-1.5e-3 or 0.0d0",
                    )
                )
                yield Token(INVALID, bad, loc(i), bad)
                i += len(bad)
                continue
            yield Token(NUMBER, parse_number(num.group(0)), loc(i), num.group(0))
            i = end
            continue
        name = _NAME.match(text, i)
        if name:
            yield Token(NAME, name.group(0).lower(), loc(i), name.group(0))
            i = name.end()
            continue
        diagnostics.append(Diagnostic(loc(i), f"unexpected character {ch!r}"))
        i += 1
