"""``mplcli scenarios``: the seed's scenario study (baseline, thrust on the parachute, hover
and thrust laterally, the one-turn parafoil), each deck's ``$search`` solved per state."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import click

from mplcli.commands._options import (
    at_least,
    count_option,
    echo_json,
    force_option,
    json_option,
    output_option,
    quiet_option,
    seed_option,
    workers_option,
)
from mplcli.errors import MplcliError


def _check(n: int, workers: int | None, only: tuple[str, ...], out: Path, pso: int) -> list[str]:
    from mplcli.mission.scenarios import SCENARIOS
    from mplcli.pipeline.io import check_output

    at_least("-n", n, 1)
    at_least("--workers", workers, 1)
    at_least("--pso", pso, 0)
    bad = [s for s in only if s not in SCENARIOS]
    if bad:
        raise MplcliError(f"--only {bad[0]!r}: expected one of {', '.join(SCENARIOS)}")
    check_output(out, "-o", kind="dir")
    return list(dict.fromkeys(only)) if only else list(SCENARIOS)


def format_report(summary: dict[str, Any]) -> str:
    """The convergence table beside the seed's, ellipses and propellant."""
    n = summary["states"]
    hx, hy = summary["handoff_ellipse_km"]
    lines = [
        f"mplcli scenarios: {n} handoff states; handoff ellipse {hx:.1f} x {hy:.1f} km",
        "",
        f"{'part':<20} {'converged':>12} {'seed':>20} {'landed ellipse km':>18} "
        f"{'median miss m':>13} {'propellant N (mean +- sd)':>26} {'flights':>8} "
        f"{'s/state':>8}",
    ]
    for part, p in summary["parts"].items():
        conv = f"{p['converged']}/{p['states']} {p['converged_pct']:.0f}%"
        seed = p["seed"].get("converged", "-")
        ex, ey = p["landed_ellipse_km"]
        ell = f"{ex:.2f} x {ey:.2f}" if ex == ex else "-"
        miss = f"{p['miss_median_m']:.0f}" if p["miss_median_m"] is not None else "-"
        prop = (
            f"{p['propellant_mean_n']:.1f} +- {p['propellant_std_n'] or 0.0:.1f}"
            if p["propellant_mean_n"] is not None
            else "-"
        )
        fl = f"{p['flights_mean']:.0f}" if p["flights_mean"] is not None else "-"
        ws = f"{p['wall_s_mean']:.2f}" if p["wall_s_mean"] is not None else "-"
        lines.append(
            f"{part:<20} {conv:>12} {seed:>20} {ell:>18} {miss:>13} {prop:>26} {fl:>8} {ws:>8}"
        )
    lines += [
        "",
        "the seed: baseline and handoff ellipses about 20 x 10 km, baseline propellant "
        "about 210 N; thrust on the parachute 216 of 235; hover part 1 99 %, part 2 76 %; "
        "one-turn parafoil landed within +-1 km",
    ]
    for part, p in summary["parts"].items():
        outcomes = ", ".join(f"{k} {v}" for k, v in p["outcomes"].items())
        lines.append(f"{part}: {outcomes}")
    within = summary.get("within") or {}
    if within:
        goal = next(iter(within.values()))["within_m"]
        lines += ["", f"converged, and converged within {goal:g} m of the target (the seed's "
                  "goal; part 1 of the hover: its hover point):"]  # fmt: skip
        for part, w in within.items():
            lines.append(f"{part:<20} {w['converged']}/{w['states']} converged, "
                         f"{w['within']}/{w['states']} within {goal:g} m")  # fmt: skip
    if summary.get("pso"):
        lines += [
            "",
            "PSO on the same problem (same variables, bounds, cost and conditions):",
            f"{'part':<20} {'state':>5} {'search cost':>12} {'pso cost':>12} "
            f"{'pso feasible':>12} {'search flights':>14} {'pso flights':>11}",
        ]
        for r in summary["pso"]:
            sc = "-" if r["search_cost"] is None else f"{r['search_cost']:.1f}"
            pc = "-" if r["pso_cost"] is None else f"{r['pso_cost']:.1f}"
            lines.append(
                f"{r['part']:<20} {r['state']:>5} {sc:>12} {pc:>12} "
                f"{str(r['pso_feasible']):>12} {r['search_flights']:>14} "
                f"{r['pso_flights']:>11}"
            )
    return "\n".join(lines) + "\n"


def _pso_rows(table: Any, sample: Any, scenarios: list[str], k: int, seed: int) -> list[dict]:
    from mplcli.mission.scenarios import SCENARIOS, pso_check, render_scenario, scenario_params

    rows = []
    for name in scenarios:  # the hover's part 1 only: part 2 starts where its search ended
        scen = SCENARIOS[name]
        for i in range(min(k, len(sample))):
            state = {
                c: float(sample.iloc[i][c])
                for c in ("gdalt", "azvelr", "gammar", "gdlat", "long", "velr")
            }
            deck = render_scenario(scen.templates[0], scenario_params(name, state), scen.parts[0])
            check = pso_check(deck, seed=seed + i)
            mine = table[(table["part"] == scen.parts[0]) & (table["state"] == i)].iloc[0]
            rows.append(
                {
                    "part": scen.parts[0],
                    "state": i,
                    "search_converged": bool(mine["converged"]),
                    "search_cost": None if mine["cost"] != mine["cost"] else float(mine["cost"]),
                    "pso_cost": check.cost,
                    "pso_feasible": check.feasible,
                    "pso_worst_violation": check.worst_violation,
                    "search_flights": int(mine["flights"]),
                    "pso_flights": check.flights,
                }
            )
    return rows


@click.command("scenarios")
@click.option(
    "--states",
    "states_path",
    type=click.Path(dir_okay=False, path_type=Path),
    help="Handoff states (Parquet or CSV) [the bundled 2,001].",
)
@count_option("States sampled uniformly at random (without replacement).", default=235)
@seed_option("Seeds the sample (and PSO).")
@click.option(
    "--only",
    multiple=True,
    help="Run only this scenario (repeatable): baseline, chute_thrust, "
    "chute_thrust_plain, hover, oneturn.",
)
@workers_option()
@output_option("Study directory (runs/NAME).", required=True)
@click.option(
    "--pso",
    type=int,
    default=0,
    show_default=True,
    help="Also solve the first K states' problem with PSO and compare.",
)
@force_option("Start over when -o holds a study with other options.")
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
@quiet_option()
@json_option("Print summary.json on stdout instead of the report.")
def scenarios(
    states_path: Path | None,
    n: int,
    seed: int,
    only: tuple[str, ...],
    workers: int | None,
    output: Path,
    pso: int,
    force: bool,
    no_plots: bool,
    quiet: bool,
    as_json: bool,
) -> None:
    """Fly the seed's scenario study on a uniform random sample of handoff states: every
    scenario deck rendered for each state and its $search solved (targeting, then
    optimization). Resumable per (scenario, state); writes scenarios.parquet, report.txt,
    summary.json and plots into -o."""
    at_least("--seed", seed, 0)
    names = _check(n, workers, only, output, pso)
    from mplcli.campaign.scenarios import run_study, summarize, summary_json
    from mplcli.handoff.states import load_states
    from mplcli.mission.scenarios import convergence
    from mplcli.pipeline.io import write_bytes_atomic, write_text_atomic
    from mplcli.pipeline.progress import compile_notice

    table, label = load_states(states_path)
    n_workers = workers if workers is not None else max(1, os.cpu_count() or 1)
    compile_notice(not quiet, compile_now=True)
    res = run_study(output, table, label, names, n, seed, n_workers, force, not quiet)
    summary = summarize(res.table, res.sample)
    summary["within"] = convergence(res.table.to_dict("records"))
    summary["seed"] = seed
    summary["wall_s"] = round(res.seconds, 1)
    if pso:
        summary["pso"] = _pso_rows(res.table, res.sample, names, pso, seed)
    report = format_report(summary)
    write_text_atomic(summary_json(summary) + "\n", output / "summary.json", "summary")
    write_text_atomic(report, output / "report.txt", "report")
    if not no_plots:
        from mplcli.plots.scenarios import study_pngs

        for name, png in study_pngs(res.table).items():
            write_bytes_atomic(png, output / name, "plot")
    if as_json:
        echo_json(summary)
        return
    click.echo(report, nl=False)
    click.echo(
        f"{output}: {res.done_before + res.done_now}/{res.total} (scenario, state) done "
        f"({res.done_now} now) in {res.seconds:.1f} s"
    )
