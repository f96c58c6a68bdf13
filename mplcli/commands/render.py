"""``mplcli render``: a Jinja template -> a checked deck."""

from __future__ import annotations

import click

from mplcli.deck.render import coerce, load_params, render_deck
from mplcli.errors import MplcliError


@click.command()
@click.argument("template")
@click.option(
    "--set",
    "sets",
    multiple=True,
    metavar="NAME=VALUE",
    help="A template parameter (repeatable); overrides --params.",
)
@click.option("--params", type=click.Path(dir_okay=False), help="Parameters from .json or .toml.")
@click.option(
    "-o",
    "--output",
    required=True,
    type=click.Path(dir_okay=False),
    help="Deck file to write (only if it checks).",
)
def render(template: str, sets: tuple[str, ...], params: str | None, output: str) -> None:
    """Render TEMPLATE (a path, or a bundled name such as 'generic') into a deck.

    The rendered deck is checked like `mplcli check` before it is written.
    """
    values = load_params(params) if params else {}
    for item in sets:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise MplcliError(f"--set {item!r}: expected NAME=VALUE")
        values[name.strip()] = coerce(value.strip())
    deck = render_deck(template, values, output)
    click.echo(f"wrote {output}: {len(deck.events)} events, sha256 {deck.sha256[:12]}")
