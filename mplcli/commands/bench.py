"""``mplcli bench``: speed benchmarks (they measure; they are never tests)."""

from __future__ import annotations

import importlib

import click

#: benchmark name -> "module:attribute" of its click command.
BENCHES: dict[str, str] = {
    "pso": "mplcli.commands.bench_pso:bench_pso",
    "engine": "mplcli.commands.bench_engine:bench_engine",
    "warm-start": "mplcli.commands.bench_ann:bench_warm_start",
}


class _LazyBenchGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(BENCHES)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if cmd_name not in BENCHES:
            return None
        module_name, attr = BENCHES[cmd_name].split(":")
        command: click.Command = getattr(importlib.import_module(module_name), attr)
        return command


@click.group(cls=_LazyBenchGroup)
def bench() -> None:
    """Run a speed benchmark and print figures to compare across machines."""
