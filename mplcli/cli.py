"""The ``mplcli`` command line.

Each command lives in its own module under :mod:`mplcli.commands` and is imported only when
it is run, so ``mplcli check`` does not pay for numpy, pandas or matplotlib, and
``mplcli --help`` imports none of them. To add a command, add one line to
:data:`SECTIONS`: its name, where its click command is, and a one-sentence summary.
"""

from __future__ import annotations

import importlib
import sys
import traceback
from typing import Any

import click

from mplcli import __version__
from mplcli.commands._options import write_sections
from mplcli.errors import DeckError, Interrupted, MplcliError

#: The commands in pipeline order, by section: (name, "module:attribute", summary).
SECTIONS: tuple[tuple[str, tuple[tuple[str, str, str], ...]], ...] = (
    ("Decks", (
        ("check", "mplcli.commands.check:check",
         "Parse and validate a deck and print its event timeline."),
        ("render", "mplcli.commands.render:render",
         "Render a Jinja template into a deck, checked before it is written."),
        ("run", "mplcli.commands.run:run",
         "Fly a deck (solving its $search first) and write the trajectory."),
    )),
    ("Monte Carlo & campaign", (
        ("dispersions", "mplcli.commands.dispersions:dispersions",
         "Fly dispersed Mars entries to parachute deploy: the handoff states."),
        ("reduce", "mplcli.commands.reduce:reduce",
         "Keep the handoff states that bound a set (the convex hulls) or fill it."),
        ("optimize", "mplcli.commands.optimize:optimize",
         "Optimize each handoff state's 25 controls with PSO (a campaign)."),
        ("continuation", "mplcli.commands.continuation:continuation",
         "Optimize states along a spanning tree, each seeded from a solved neighbour."),
        ("reach", "mplcli.commands.reach:reach",
         "Tell which of a campaign's missed states can land on the target at all."),
        ("report", "mplcli.commands.report:report",
         "Print a campaign's Table 3, statistics and worst states, and draw its plots."),
        ("closed-loop", "mplcli.commands.closed_loop:closed_loop",
         "Fly handoff states through dispersed descents, open or closed loop, and compare."),
    )),
    ("Generators", (
        ("train-ann", "mplcli.commands.train_ann:train_ann",
         "Train a generator that predicts a new state's controls from campaigns."),
        ("evaluate-ann", "mplcli.commands.evaluate_ann:evaluate_ann",
         "Fly a generator open loop on held-out states and report the misses."),
    )),
    ("Studies", (
        ("scenarios", "mplcli.commands.scenarios:scenarios",
         "Run the seed's scenario study: four descent architectures, each deck solved."),
        ("validation", "mplcli.commands.validation:validation",
         "Run the seed's validation study: inverse controllers for the fire-wire time."),
        ("terrain", "mplcli.commands.terrain:terrain",
         "Record the topography sensor along trajectories over a terrain, and plot it."),
    )),
    ("Tools", (
        ("pso", "mplcli.commands.pso:pso",
         "Run the PSO toolbox on a test function."),
        ("bench", "mplcli.commands.bench:bench",
         "Measure the engine's and the PSO's speed and what a warm start saves."),
    )),
)  # fmt: skip

#: command name -> "module:attribute" of its click command.
COMMANDS: dict[str, str] = {name: where for _, rows in SECTIONS for name, where, _ in rows}
#: command name -> its one-sentence summary in ``mplcli --help``.
SUMMARIES: dict[str, str] = {name: text for _, rows in SECTIONS for name, _, text in rows}


class LazyGroup(click.Group):
    """A group whose subcommands are imported on first use, listed in pipeline order."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        extra = sorted(set(super().list_commands(ctx)) - set(COMMANDS))
        return list(COMMANDS) + extra

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name in COMMANDS:
            module_name, attr = COMMANDS[cmd_name].split(":")
            command: click.Command = getattr(importlib.import_module(module_name), attr)
            return command
        return super().get_command(ctx, cmd_name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands by section, in pipeline order, each with its whole summary."""
        sections = [(title, [(name, SUMMARIES[name]) for name, _, _ in rows])
                    for title, rows in SECTIONS]  # fmt: skip
        extra = [(name, cmd.get_short_help_str(formatter.width))
                 for name in sorted(super().list_commands(ctx)) if name not in COMMANDS
                 for cmd in [super().get_command(ctx, name)] if cmd is not None]  # fmt: skip
        write_sections(formatter, [*sections, ("Other commands", extra)])


@click.group(
    cls=LazyGroup,
    context_settings={"help_option_names": ["-h", "--help"]},
    epilog="Run 'mplcli COMMAND --help' for a command's options. A user error prints one "
    "line and exits with status 2 (--debug shows the traceback).",
)
@click.version_option(__version__, prog_name="mplcli", help="Show the version and exit.")
@click.option("--debug", is_flag=True, help="Show Python tracebacks for errors.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """mplcli: the Mars precision-landing pipeline, from POST-style decks through PSO
    campaigns to trained generators."""
    ctx.obj = {"debug": debug}


def main(argv: list[str] | None = None) -> Any:
    """Run the CLI; user errors print one clear message and exit non-zero."""
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    try:
        result = cli.main(args=argv, prog_name="mplcli", standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("Interrupted.", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except MplcliError as exc:
        if debug:
            traceback.print_exc()
        plain = isinstance(exc, (DeckError, Interrupted))
        click.echo(str(exc) if plain else f"error: {exc}", err=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        click.echo("Interrupted.", err=True)
        sys.exit(130)
    except OSError as exc:  # a disk or file-system failure the checks could not foresee
        if debug:
            traceback.print_exc()
        name = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"error: {name}{exc.strerror or exc}", err=True)
        sys.exit(2)
    if isinstance(result, int) and result != 0:
        sys.exit(result)
    return result
