"""``mplcli bench warm-start``: PSO cost evaluations to 10 m with and without an ANN warm start.

For each of ``--n`` held-out states (a seeded sample of the bundled states, excluding the
model's training states), the campaign's PSO (its configuration, no restarts) runs twice
from the same random stream: cold, and with the model's seed particles
(:func:`mplcli.ann.warmstart.seed_positions`). Each run stops when its best trajectory lands
within ``--goal-m``; the table gives the evaluations each needed. A state that never got
there counts as the whole budget, so cold figures are lower bounds.
"""

from __future__ import annotations

from pathlib import Path

import click


@click.command("warm-start")
@click.argument("model", type=click.Path(path_type=Path))
@click.option("--n", type=int, default=12, show_default=True, help="Held-out states.")
@click.option("--seed", type=int, default=0, show_default=True)
@click.option("--seeds", "count", type=int, default=4, show_default=True,
              help="Particles seeded per swarm.")  # fmt: skip
@click.option("--goal-m", type=float, default=10.0, show_default=True)
@click.option("--epochs", type=int, help="PSO epoch budget per run (default: the config's).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False, path_type=Path),
              help="Campaign TOML merged over the defaults.")  # fmt: skip
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the per-state table (Parquet).")  # fmt: skip
def bench_warm_start(model: Path, n: int, seed: int, count: int, goal_m: float,
                     epochs: int | None, config_path: Path | None,
                     output: Path | None) -> None:  # fmt: skip
    """Evaluations the campaign's PSO needs to reach --goal-m, cold vs warm-started by MODEL."""
    from mplcli.ann.evaluate import EvalConfig, select_states
    from mplcli.ann.model import load_model
    from mplcli.ann.warmstart import measure, summarize
    from mplcli.campaign.config import load_config
    from mplcli.pipeline.states import write_states

    ann = load_model(model)
    overrides: dict[str, dict[str, object]] = {"pso": {"restart_stall_epochs": None}}
    if epochs is not None:
        overrides["pso"]["epochs"] = epochs
    config = load_config(config_path, overrides)
    states, label, _ = select_states(ann, EvalConfig(model=str(model), out="-", n=n, seed=seed))
    table = measure(ann, states, config, count, goal_m, seed)
    budget = config.swarm.particles * (config.swarm.epochs + 1)
    s = summarize(table, budget)
    click.echo(f"warm start by {model} ({ann.kind}), {len(table)} held-out states ({label}), "
               f"goal {goal_m:g} m, budget {budget} evaluations per run")  # fmt: skip
    click.echo("  state   cold evals   warm evals   cold first miss   warm first miss")
    for rec in table.to_dict("records"):
        cold, warm = (_count(rec[k]) for k in ("cold_evaluations", "warm_evaluations"))
        click.echo(f"  {int(rec['state']):5d}   {cold:>10}   {warm:>10}   "
                   f"{float(rec['cold_first_miss_m']):13.1f} m   "
                   f"{float(rec['warm_first_miss_m']):13.1f} m")  # fmt: skip
    click.echo(
        f"  reached {goal_m:g} m: cold {s['cold_reached_percent']:.0f}%, warm "
        f"{s['warm_reached_percent']:.0f}%; median evaluations cold "
        f"{s['cold_median_evaluations']:.0f}, warm {s['warm_median_evaluations']:.0f} "
        f"(ratio {s['median_ratio']:.2f}); mean cold {s['cold_mean_evaluations']:.0f}, warm "
        f"{s['warm_mean_evaluations']:.0f} (ratio {s['mean_ratio']:.2f})"
    )
    if output is not None:
        write_states(table, output)


def _count(value: object) -> str:
    """An evaluation count, or '-' where the goal was never reached."""
    try:
        number = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return "-"
    return "-" if number != number else str(int(number))
