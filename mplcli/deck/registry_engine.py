"""Deck variables the trajectory engine adds beyond the seed's decks.

Kept apart from :mod:`mplcli.deck.registry` so the engine can declare what it reads (for
example a named atmosphere model) without editing the core registry; the registry merges
these in and rejects duplicates.
"""

from __future__ import annotations

from mplcli.deck.registry import Var  # noqa: F401  (used by entries below)

EXTRA_VARS: list[Var] = []
