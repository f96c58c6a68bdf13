"""Deck syntax: tokens -> blocks of raw assignments (no knowledge of variables yet).

::

    deck       := block*
    block      := OPENER assignment* '$'
    assignment := NAME ['(' INTEGER ')'] '=' value {',' value} [',']
    value      := NUMBER | STRING            (quoted or Hollerith)

A value list runs on across lines until the next ``name =``, ``name(i) =`` or ``$``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mplcli.deck.lexer import (
    CLOSE,
    COMMA,
    EQ,
    INVALID,
    LPAREN,
    NAME,
    NUMBER,
    OPEN,
    RPAREN,
    STRING,
    Token,
)
from mplcli.errors import Diagnostic, SourceLoc

BLOCK_NAMES = ("search", "gendat", "tblmlt", "tab", "stab")


@dataclass
class RawAssignment:
    name: str
    index: int | None
    values: list[Token]
    loc: SourceLoc


@dataclass
class Block:
    name: str
    loc: SourceLoc
    assignments: list[RawAssignment] = field(default_factory=list)


class _Parser:
    def __init__(self, tokens: list[Token], diagnostics: list[Diagnostic]) -> None:
        self.tokens = tokens
        self.pos = 0
        self.diagnostics = diagnostics

    def peek(self, offset: int = 0) -> Token | None:
        i = self.pos + offset
        return self.tokens[i] if i < len(self.tokens) else None

    def error(self, loc: SourceLoc, message: str) -> None:
        self.diagnostics.append(Diagnostic(loc, message))

    def at_assignment_start(self) -> bool:
        tok, nxt = self.peek(), self.peek(1)
        return tok is not None and tok.kind == NAME and nxt is not None and nxt.kind in (EQ, LPAREN)

    def skip_to_recovery_point(self) -> None:
        while (tok := self.peek()) is not None:
            if tok.kind in (OPEN, CLOSE) or self.at_assignment_start():
                return
            self.pos += 1

    def blocks(self) -> list[Block]:
        out: list[Block] = []
        while (tok := self.peek()) is not None:
            if tok.kind != OPEN:
                self.error(
                    tok.loc,
                    f"expected a block opener such as l$gendat, found {tok.describe()} "
                    "outside any block",
                )
                while (t := self.peek()) is not None and t.kind != OPEN:
                    self.pos += 1
                continue
            self.pos += 1
            if tok.value not in BLOCK_NAMES:
                self.error(
                    tok.loc,
                    f"unknown block {tok.raw!r}: expected one of "
                    + ", ".join(f"${b}" for b in BLOCK_NAMES),
                )
            block = Block(str(tok.value), tok.loc)
            out.append(block)
            self.block_body(block)
        return out

    def block_body(self, block: Block) -> None:
        while (tok := self.peek()) is not None:
            if tok.kind == CLOSE:
                self.pos += 1
                return
            if tok.kind == OPEN:
                self.error(
                    block.loc,
                    f"block ${block.name} is not closed: expected '$' before "
                    f"{tok.raw} at line {tok.loc.line}",
                )
                return
            if tok.kind == COMMA:  # a stray comma between assignments is harmless
                self.pos += 1
                continue
            self.assignment(block)
        self.error(block.loc, f"block ${block.name} is not closed: expected '$' before the end")

    def assignment(self, block: Block) -> None:
        name = self.peek()
        assert name is not None
        if name.kind != NAME:
            self.error(name.loc, f"expected a variable name, found {name.describe()}")
            self.pos += 1
            self.skip_to_recovery_point()
            return
        self.pos += 1
        index: int | None = None
        if (tok := self.peek()) is not None and tok.kind == LPAREN:
            self.pos += 1
            idx, close = self.peek(), self.peek(1)
            if (
                idx is None
                or idx.kind != NUMBER
                or not isinstance(idx.value, int)
                or close is None
                or close.kind != RPAREN
            ):
                where = idx.loc if idx is not None else tok.loc
                self.error(where, f"expected an integer index as in {name.value}(3) = ...")
                self.skip_to_recovery_point()
                return
            index = idx.value
            self.pos += 2
        eq = self.peek()
        if eq is None or eq.kind != EQ:
            where = eq.loc if eq is not None else name.loc
            found = eq.describe() if eq is not None else "the end of the deck"
            self.error(where, f"expected '=' after {name.raw!r}, found {found}")
            self.skip_to_recovery_point()
            return
        self.pos += 1
        values: list[Token] = []
        errors_before = len(self.diagnostics)
        while True:
            tok = self.peek()
            if tok is None or tok.kind in (OPEN, CLOSE) or self.at_assignment_start():
                break
            if tok.kind in (NUMBER, STRING, INVALID):
                values.append(tok)
                self.pos += 1
                nxt = self.peek()
                if nxt is not None and nxt.kind == COMMA:
                    self.pos += 1
                    continue
                if nxt is None or nxt.kind in (OPEN, CLOSE) or self.at_assignment_start():
                    break
                self.error(nxt.loc, f"expected ',' between values, found {nxt.describe()}")
                self.skip_to_recovery_point()
                break
            if tok.kind == COMMA:
                self.error(tok.loc, "expected a value before ','")
                self.pos += 1
                continue
            hint = {"l": " (the letter l for the digit 1?)", "o": " (the letter o for 0?)"}
            self.error(
                tok.loc,
                f"expected a value (a number, 'string' or Hollerith such as 6HTDURP), "
                f"found {tok.describe()}{hint.get(str(tok.value), '')}",
            )
            self.pos += 1
            self.skip_to_recovery_point()
            break
        if not values:
            if len(self.diagnostics) == errors_before:
                self.error(name.loc, f"{name.raw!r} has no value: expected {name.raw} = value")
            return
        block.assignments.append(RawAssignment(str(name.value), index, values, name.loc))


def parse_blocks(tokens: list[Token], diagnostics: list[Diagnostic]) -> list[Block]:
    """Group ``tokens`` into blocks; syntax errors go to ``diagnostics``."""
    return _Parser(tokens, diagnostics).blocks()
