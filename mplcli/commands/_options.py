"""The options every command spells the same way, and the checks they share.

One convention across the commands: ``-o/--output`` for every output path, ``--quiet`` for
no progress, ``-n`` for a count of states or cases, ``--seed``, ``--workers``, ``--force``,
and ``--json`` for a machine-readable summary on stdout. The decorators below give each
one the same names and wording everywhere.

Old spellings (``--out``, ``--no-progress``, ``--n``) still work, as hidden aliases
(:class:`AliasOption`): existing scripts keep running, and ``--help`` shows only the
current names.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import click

from mplcli.errors import MplcliError

if TYPE_CHECKING:
    from mplcli.environment.terrain.hazard import HazardSettings

F = TypeVar("F", bound=Callable[..., Any])

#: The option help of ``--quiet``, the same on every command.
QUIET_HELP = "No progress bar or progress lines on stderr."
#: The option help of ``--json`` where a command does not say more.
JSON_HELP = "Print a machine-readable summary (JSON) on stdout instead of the text."


class AliasOption(click.Option):
    """A click option whose ``hidden_aliases`` (old spellings) are accepted but left out
    of ``--help``.

    Parameters
    ----------
    hidden_aliases
        Option strings (among the declarations) to accept silently, e.g. ``("--out",)``.
    """

    def __init__(self, *args: Any, hidden_aliases: tuple[str, ...] = (), **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.hidden_aliases = tuple(hidden_aliases)

    def get_help_record(self, ctx: click.Context) -> tuple[str, str] | None:
        """The help line, naming only the option strings that are not hidden aliases."""
        if not self.hidden_aliases:
            return super().get_help_record(ctx)
        opts, secondary = self.opts, self.secondary_opts
        self.opts = [o for o in opts if o not in self.hidden_aliases]
        self.secondary_opts = [o for o in secondary if o not in self.hidden_aliases]
        try:
            return super().get_help_record(ctx)
        finally:
            self.opts, self.secondary_opts = opts, secondary


def option(*decls: str, hidden: tuple[str, ...] = (), **kwargs: Any) -> Callable[[F], F]:
    """:func:`click.option` with old spellings ``hidden`` from ``--help``.

    Parameters
    ----------
    decls
        The option strings shown in ``--help``, then the parameter name.
    hidden
        Old option strings that still work.
    kwargs
        Passed to :func:`click.option`.
    """
    *names, param = decls
    return click.option(*names, *hidden, param, cls=AliasOption, hidden_aliases=hidden, **kwargs)


def output_option(
    help: str, required: bool = False, default: Path | None = None
) -> Callable[[F], F]:
    """``-o/--output PATH`` (old spelling ``--out``), the parameter ``output``.

    Parameters
    ----------
    help
        What is written there (a file or a directory, and what it holds).
    required
        Whether the option must be given.
    default
        The path written when the option is not given (shown in ``--help``).
    """
    return option(
        "-o", "--output", "output", hidden=("--out",), required=required, default=default,
        show_default=default is not None, type=click.Path(path_type=Path), help=help,
    )  # fmt: skip


def quiet_option() -> Callable[[F], F]:
    """``--quiet`` (old spelling ``--no-progress``), the parameter ``quiet``."""
    return option("--quiet", "quiet", hidden=("--no-progress",), is_flag=True, help=QUIET_HELP)


def json_option(help: str = JSON_HELP) -> Callable[[F], F]:
    """``--json``, the parameter ``as_json``."""
    return click.option("--json", "as_json", is_flag=True, help=help)


def seed_option(help: str, default: int | None = 0) -> Callable[[F], F]:
    """``--seed INTEGER``, the parameter ``seed`` (``default`` None: the command's own)."""
    return click.option(
        "--seed", "seed", type=int, default=default, show_default=default is not None, help=help
    )


def workers_option(help: str = "Parallel worker processes [default: the number of CPUs].",
                   default: int | None = None) -> Callable[[F], F]:  # fmt: skip
    """``--workers INTEGER``, the parameter ``workers``."""
    return click.option(
        "--workers", "workers", type=int, default=default, show_default=default is not None,
        help=help,
    )  # fmt: skip


def force_option(help: str) -> Callable[[F], F]:
    """``--force``, the parameter ``force``."""
    return click.option("--force", "force", is_flag=True, help=help)


def count_option(help: str, default: int | None = None) -> Callable[[F], F]:
    """``-n INTEGER`` (old spelling ``--n``), the parameter ``n``."""
    return option(
        "-n", "n", hidden=("--n",), type=int, default=default,
        show_default=default is not None, help=help,
    )  # fmt: skip


def hazard_map_options(margin_help: str) -> Callable[[F], F]:
    """``--footprint``, ``--slope-limit``, ``--roughness-limit`` and ``--hazard-margin``:
    the settings of :class:`mplcli.environment.terrain.hazard` maps (the margin's help
    says what it stands for where it is used)."""

    def decorate(func: F) -> F:
        for decorator in reversed(
            [
                click.option("--footprint", "footprint_m", type=float, default=4.0,
                             show_default=True,
                             help="Hazard map: the lander's footprint diameter (m)."),
                click.option("--slope-limit", "slope_limit_deg", type=float, default=15.0,
                             show_default=True,
                             help="Hazard map: the steepest slope over the footprint (deg)."),
                click.option("--roughness-limit", "roughness_limit_m", type=float,
                             default=0.35, show_default=True,
                             help="Hazard map: the tallest rock or plane residual under the "
                                  "lander (m)."),
                click.option("--hazard-margin", "margin_m", type=float, default=5.0,
                             show_default=True, help=margin_help),
            ]
        ):  # fmt: skip
            func = decorator(func)
        return func

    return decorate


def hazard_settings(
    footprint_m: float, slope_limit_deg: float, roughness_limit_m: float, margin_m: float
) -> HazardSettings:
    """The :func:`hazard_map_options`' values, checked, as the map's settings."""
    from mplcli.environment.terrain.hazard import HazardSettings

    positive("--footprint", footprint_m)
    positive("--slope-limit", slope_limit_deg)
    if not slope_limit_deg < 90.0:
        raise MplcliError(f"--slope-limit must be < 90, got {slope_limit_deg:g}")
    positive("--roughness-limit", roughness_limit_m)
    at_least("--hazard-margin", margin_m, 0.0)
    if not math.isfinite(margin_m):
        raise MplcliError(f"--hazard-margin must be finite, got {margin_m:g}")
    return HazardSettings(footprint_m, slope_limit_deg, roughness_limit_m, margin_m)


def at_least(option_name: str, value: float | None, low: float) -> None:
    """Raise ``OPTION must be >= LOW, got VALUE`` unless ``value`` is None or >= ``low``."""
    if value is not None and not value >= low:
        raise MplcliError(f"{option_name} must be >= {low:g}, got {value:g}")


def positive(option_name: str, value: float | None) -> None:
    """Raise ``OPTION must be > 0, got VALUE`` unless ``value`` is None or finite and > 0."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise MplcliError(f"{option_name} must be > 0, got {value:g}")


def fraction(option_name: str, value: float | None, zero: bool = True) -> None:
    """Raise unless ``value`` is None or in [0, 1] (``zero`` False: in (0, 1])."""
    if value is None:
        return
    ok = (0.0 <= value <= 1.0) if zero else (0.0 < value <= 1.0)
    if not ok:
        span = "[0, 1]" if zero else "(0, 1]"
        raise MplcliError(f"{option_name} must be in {span} (a fraction), got {value:g}")


def existing(option_name: str, path: Path | None, kind: str = "file") -> None:
    """Raise unless the input ``path`` (None: not given) exists as a ``kind`` ("file",
    "dir" or "any")."""
    if path is None:
        return
    if not path.exists():
        what = "directory" if kind == "dir" else "file"
        raise MplcliError(f"{option_name} {path}: no such {what}")
    if kind == "file" and path.is_dir():
        raise MplcliError(f"{option_name} {path}: is a directory; expected a file")
    if kind == "dir" and not path.is_dir():
        raise MplcliError(f"{option_name} {path}: is a file; expected a directory")


def plain(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples, paths and non-finite floats made
    JSON-able (NaN and infinities become null)."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if hasattr(value, "tolist") and callable(value.tolist):  # numpy scalars and arrays
        return plain(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, bool | int | float | str):
        return value
    return str(value)


def echo_json(data: Any) -> None:
    """Print ``data`` as indented, strictly valid JSON on stdout (see :func:`plain`)."""
    click.echo(json.dumps(plain(data), indent=2, allow_nan=False))


def write_sections(
    formatter: click.HelpFormatter, sections: Sequence[tuple[str, Sequence[tuple[str, str]]]]
) -> None:
    """Write a group's commands under section headings, each with its whole summary
    (wrapped, never cut), in the order given.

    Parameters
    ----------
    formatter
        The help formatter of the group's ``format_commands``.
    sections
        ``(heading, [(command, summary), ...])`` in the order to show.
    """
    for heading, rows in sections:
        if rows:
            with formatter.section(heading):
                formatter.write_dl(list(rows))
