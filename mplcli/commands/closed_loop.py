"""``mplcli closed-loop``: a Monte Carlo over handoff states x dispersed descents, flown open
loop or under a guidance law, with a report putting the guidances side by side."""

from __future__ import annotations

import dataclasses
import hashlib
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from mplcli.commands._options import (
    at_least,
    echo_json,
    existing,
    force_option,
    hazard_map_options,
    hazard_settings,
    json_option,
    output_option,
    positive,
    quiet_option,
    seed_option,
    workers_option,
)
from mplcli.environment.terrain.hazard import HazardSettings
from mplcli.errors import MplcliError

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np
    import pandas as pd

    from mplcli.environment.dispersed import DescentDispersions
    from mplcli.mission.closedloop import StateTask
    from mplcli.mission.retarget import HazardTask

#: Worst cases drawn in the ground-track figure, per guidance.
WORST_TRACKS = 3
#: Worst cases listed in the report (with the command that re-flies each).
WORST_LISTED = 5


def _controls(source: str, table: pd.DataFrame) -> tuple[np.ndarray, dict[str, float], str]:
    """The open-loop controls of every state of ``table``, the target they aim at, and
    how the manifest names their source (``--controls``)."""
    import numpy as np

    from mplcli.campaign.reader import is_campaign, read_campaign
    from mplcli.generators.bundled import describe, is_bundled, resolve
    from mplcli.mission.flight import clip_controls
    from mplcli.pipeline.columns import CAMPAIGN_INITIAL, HANDOFF, SPHERICAL

    if is_bundled(source):
        from mplcli.generators.firstorder import FirstOrderModel, load_generator

        model = load_generator(resolve(source))
        if not isinstance(model, FirstOrderModel):  # pragma: no cover - the bundled one is
            raise MplcliError("--controls bundled: the bundled generator is not first-order")
        controls = model.controls(table)[0]
        return clip_controls(controls), dict(model.target), f"bundled ({describe()})"
    path = Path(source)
    if not path.is_dir() or not is_campaign(path):
        raise MplcliError(f"--controls {source}: expected 'bundled' or a campaign directory "
                          "(mplcli optimize -o)")  # fmt: skip
    campaign = read_campaign(path)
    campaign.require(list(CAMPAIGN_INITIAL))
    res = campaign.results
    spherical_initial = [CAMPAIGN_INITIAL[HANDOFF.index(c)] for c in SPHERICAL]
    known = res[spherical_initial].to_numpy(float)
    mine = table[list(SPHERICAL)].to_numpy(float)
    scale = np.maximum(np.abs(known).max(axis=0), 1.0)
    rows = []
    for i, state in enumerate(mine):
        d = (np.abs(known - state) / scale).max(axis=1)
        j = int(np.argmin(d))
        if d[j] > 1e-6:
            raise MplcliError(f"--controls {source}: STATES row {i} is not one of the "
                              f"campaign's {len(res)} solved states")  # fmt: skip
        rows.append(j)
    return campaign.controls()[rows], campaign.target, str(path)


def _decks(table: pd.DataFrame, controls: np.ndarray, target: dict[str, float],
           terrains: list[str] | None = None) -> list[str]:  # fmt: skip
    """Each state's open-loop deck; over ``terrains`` (one per state), landing on it: the
    target's altitude the ground's height there."""
    from mplcli.mission.controls import render_state_text
    from mplcli.mission.program import landing_target

    texts = []
    for i, rec in enumerate(table.to_dict("records")):
        state = {str(k): v for k, v in rec.items()}
        title = f"closed-loop state {i}"
        if terrains is None:
            texts.append(render_state_text(state, controls[i], target, title=title))
            continue
        aim = landing_target(target, terrains[i])
        texts.append(render_state_text(state, controls[i], aim, title=title,
                                       terrain=terrains[i]))  # fmt: skip
    return texts


def _digest(*parts: str) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(p.encode())
        h.update(b"\0")
    return h.hexdigest()


def format_report(summary: dict[str, Any]) -> str:
    """The report's text: one column per guidance, then the worst cases."""
    groups = summary["guidance"]
    names = list(groups)
    w = max(14, *(len(n) + 2 for n in names))
    lines = [f"mplcli closed-loop: {summary['output']}",
             f"{summary['states']} handoff states x {summary['cases_per_state']} dispersed "
             f"cases, seed {summary['seed']}; controls: {summary['controls']}", ""]  # fmt: skip
    lines.append(f"{'':<34}" + "".join(f"{n:>{w}}" for n in names))

    def row(label: str, key: str, fmt: str, sub: str | None = None) -> None:
        vals = []
        for n in names:
            v = groups[n][key] if sub is None else groups[n][key][sub]
            vals.append("-" if v is None else format(v, fmt))
        lines.append(f"{label:<34}" + "".join(f"{v:>{w}}" for v in vals))

    row("cases", "cases", "d")
    row("within 100 m (%)", "percent_within_100m", ".1f")
    row("within 10 m (%)", "percent_within_10m", ".1f")
    row("touchdown <= 1 m/s (%)", "percent_at_most_1mps", ".1f")
    row("within 10 m and <= 1 m/s (%)", "percent_within_10m_and_1mps", ".1f")
    row("miss median (m)", "miss_m", ".1f", "median")
    row("miss 90 % (m)", "miss_m", ".1f", "p90")
    row("miss worst (m)", "miss_m", ".1f", "max")
    row("touchdown speed median (m/s)", "touchdown_speed_mps", ".2f", "median")
    row("touchdown speed worst (m/s)", "touchdown_speed_mps", ".2f", "max")
    row("propellant used mean (N)", "propellant_used_n", ".1f", "mean")
    row("propellant used max (N)", "propellant_used_n", ".1f", "max")
    row("max tilt flown (deg)", "max_tilt_deg", ".1f")
    row("max dynamic pressure (Pa)", "max_q_pa", ".1f")
    row("max bank flown (deg)", "max_bank_deg", ".1f")
    if all("hazards" in groups[n] for n in names):
        row("on safe ground (%)", "hazards", ".1f", "percent_on_safe_ground")
        row("retargeted (%)", "hazards", ".1f", "percent_retargeted")
        row("retarget median, all (m)", "hazards", ".1f", "retarget_median_m")
        row("retarget median, moved (m)", "hazards", ".1f", "retarget_moved_median_m")
        row("kept: no safe spot, no jettison", "hazards", "d", "no_safe_spot")
    row("guidance cycles (mean)", "guidance_cycles_mean", ".0f")
    row("guidance compute median (us/cycle)", "guidance_us_per_cycle", ".2f", "median")
    row("guidance compute 99 % (us/cycle)", "guidance_us_per_cycle", ".2f", "p99")
    if all("nominal" in groups[n] for n in names):
        lines.append("undispersed (each state's nominal case, once):")
        row("  within 100 m (%)", "nominal", ".1f", "percent_within_100m")
        row("  within 10 m (%)", "nominal", ".1f", "percent_within_10m")
        row("  touchdown <= 1 m/s (%)", "nominal", ".1f", "percent_at_most_1mps")
        nested = {n: groups[n]["nominal"]["miss_m"] for n in names}
        vals = ["-" if nested[n]["median"] is None else f"{nested[n]['median']:.1f}" for n in names]
        lines.append(f"{'  miss median (m)':<34}" + "".join(f"{v:>{w}}" for v in vals))
    if summary.get("terrain"):
        lines += ["", f"terrain: {summary['terrain']}" + (" (seed + state: each state its "
                                                           "own patch)"
                                                           if summary.get("terrain_per_state")
                                                           else "")]  # fmt: skip
        if any(n.endswith(AVOID_SUFFIX) for n in names):
            lines.append("retargeted guidances (+avoid): the misses are to the target "
                         "chosen at the jettison")  # fmt: skip
    lines += [
        "",
        "dynamic pressure, bank and thrust tilt from the vertical: the largest the engine "
        "measured on any integration step",
        f"propellant carried: {summary['propellant_carried_n']:.1f} N",
    ]
    for n in names:
        lines += ["", f"worst cases, {n}: (re-fly one with the command in report.json)"]
        for w_ in summary["worst"].get(n, []):
            lines.append(f"  state {w_['state']:>4} case {w_['case']:>3} (descent case "
                         f"{w_['case_index']}): miss {w_['miss_m']:.1f} m, "
                         f"{w_['touchdown_speed_mps']:.2f} m/s, {w_['status']}")  # fmt: skip
    return "\n".join(lines) + "\n"


#: The suffix of a guidance flown with hazard avoidance (its sub-directory and label).
AVOID_SUFFIX = "+avoid"


def _task_for(
    out: Path,
    row: Any,
    dispersions: Any,
    hazards: Callable[[str, int], HazardTask | None] | None = None,
) -> StateTask:
    from mplcli.mission.closedloop import StateTask, deck_path

    path = deck_path(out, str(row["guidance"]), int(row["state"]))
    hz = None if hazards is None else hazards(str(row["guidance"]), int(row["state"]))
    return StateTask(int(row["state"]), int(row["source_index"]), path.read_text(), str(path),
                     (int(row["case_index"]),), str(row["guidance"]), float(row["rate_hz"]),
                     dispersions, hazards=hz)  # fmt: skip


def report_groups(out: Path, results: pd.DataFrame,
                  compare: Path | None = None) -> dict[str, tuple[Path, pd.DataFrame]]:  # fmt: skip
    """The report's columns: each guidance of ``out`` (``open`` first), then each of the
    ``compare`` directory, labelled ``G [DIR]``; with the directory each was flown in."""
    import pandas as pd

    out_groups: dict[str, tuple[Path, pd.DataFrame]] = {}
    sources = [(out, results, "")]
    if compare is not None:
        sources.append((compare, pd.read_parquet(compare / "results.parquet"),
                        f" [{compare.name}]"))  # fmt: skip
    for where, table, tag in sources:
        names = sorted({str(g) for g in table["guidance"]}, key=lambda g: (g != "open", g))
        for g in names:
            rows = table[table["guidance"] == g].reset_index(drop=True)
            out_groups[f"{g}{tag}"] = (where, rows)
    return out_groups


def check_compare(compare: Path, identity: dict[str, Any]) -> None:
    """Refuse a ``--compare`` directory that is not a closed-loop run of the same states,
    cases per state, seed and dispersions (its controls may differ)."""
    import json

    from mplcli.mission.closedloop import KIND

    existing("--compare", compare, "dir")
    try:
        manifest = json.loads((compare / "manifest.json").read_text())
    except (OSError, ValueError):
        manifest = None
    if not isinstance(manifest, dict) or manifest.get("kind") != KIND:
        raise MplcliError(f"--compare {compare}: not a closed-loop run directory "
                          "(mplcli closed-loop -o)")  # fmt: skip
    if not (compare / "results.parquet").is_file():
        raise MplcliError(f"--compare {compare}: no results.parquet yet; run it to the end")
    theirs = manifest.get("identity", {})
    names = {"states_sha256": "STATES", "cases_per_state": "--cases-per-state",
             "seed": "--seed", "dispersions_sha256": "the descent dispersions"}  # fmt: skip
    differ = [opt for key, opt in names.items() if theirs.get(key) != identity.get(key)]
    if differ:
        raise MplcliError(f"--compare {compare}: flew other cases ({', '.join(differ)} "
                          "differ); compare runs of the same states, cases and seed")  # fmt: skip


def build_report(out: Path, groups: dict[str, tuple[Path, pd.DataFrame]], meta: dict[str, Any],
                 dispersions: Any, plots: bool,
                 hazards: Callable[[str, int], HazardTask | None] | None = None,
                 ) -> dict[str, Any]:  # fmt: skip
    """Write report.txt, report.json and plots/*.png, one column per group
    (:func:`report_groups`); ``hazards`` gives a guidance's state its terrain and avoidance
    (the worst cases are re-flown with them)."""
    from mplcli.environment.geodesy import tangent_offsets
    from mplcli.mission.closedloop import (
        deck_path,
        dispersed_state,
        refly,
        summarize,
        worst_cases,
    )
    from mplcli.mission.dispersed import case_command
    from mplcli.mission.vehicle import mpl_vehicle
    from mplcli.pipeline.io import json_bytes, write_bytes_atomic, write_text_atomic

    order = list(groups)
    summary: dict[str, Any] = {**meta, "output": str(out),
                               "propellant_carried_n": mpl_vehicle().propellant_n,
                               "guidance": {}, "worst": {}}  # fmt: skip
    tracks: dict[str, list[tuple[str, Any, Any]]] = {}
    for g in order:
        where, rows = groups[g]
        summary["guidance"][g] = summarize(rows)
        worst = worst_cases(rows, WORST_LISTED)
        listed = []
        for k, (_, w) in enumerate(worst.iterrows()):
            task = _task_for(where, w, dispersions, hazards if where == out else None)
            entry = {key: w[key] for key in ("state", "case", "case_index", "miss_m",
                                             "touchdown_speed_mps", "status")}  # fmt: skip
            entry["deck"] = str(deck_path(where, str(w["guidance"]), int(w["state"])))
            entry["refly"] = case_command(entry["deck"], dispersed_state(task),
                                          int(w["case_index"]))  # fmt: skip
            if task.hazards is not None and task.hazards.avoid:
                entry["refly"] += "".join(f" --set '{key}={value!r}'" for key, value in
                                          _aim_overrides(w).items())  # fmt: skip
            listed.append(entry)
            if plots and k < WORST_TRACKS:
                batch = refly(task, 0)
                tr = batch.trajectory(0)
                lon0, lat0, alt0 = tr.target  # lonref, latrefgd, altref
                north, east = tangent_offsets(tr.columns["gdlat"], tr.columns["long"], lat0,
                                              lon0, alt0)  # fmt: skip
                tracks.setdefault(g, []).append(
                    (f"state {w['state']} case {w['case']}: {w['miss_m']:.0f} m", north, east)
                )
        summary["worst"][g] = listed
    write_text_atomic(format_report(summary), out / "report.txt", "report")
    write_bytes_atomic(json_bytes(_plain(summary)), out / "report.json", "report")
    if plots:
        from mplcli.plots import closedloop as P

        folder = out / "plots"
        folder.mkdir(exist_ok=True)
        title = f"{meta['states']} states x {meta['cases_per_state']} cases, seed {meta['seed']}"
        miss = {g: groups[g][1]["miss_m"].to_numpy(float) for g in order}
        speed = {g: groups[g][1]["touchdown_speed_mps"].to_numpy(float) for g in order}
        prop = {g: groups[g][1]["propellant_used_n"].to_numpy(float) for g in order}
        pngs = {"miss_cdf.png": P.miss_cdf_png(miss, title),
                "touchdown_speed_cdf.png": P.speed_cdf_png(speed, title),
                "propellant.png": P.propellant_png(prop, mpl_vehicle().propellant_n, title),
                "worst_ground_tracks.png": P.ground_tracks_png(tracks, title)}  # fmt: skip
        for name, png in pngs.items():
            write_bytes_atomic(png, folder / name, "plot")
    return summary


def _aim_overrides(row: Any) -> dict[str, float]:
    """The powered law's aim offset a retargeted case flew (``gpar(15..17)@250``)."""
    from mplcli.mission.hazards import aim_keys

    values = (row["aim_north_m"], row["aim_east_m"], row["aim_up_m"])
    return {k: float(v) for k, v in zip(aim_keys(), values, strict=True)}


def _plain(data: Any) -> Any:
    from mplcli.commands._options import plain

    return plain(data)


@click.command("closed-loop")
@click.argument("states", type=click.Path(path_type=Path))
@output_option("Run directory (runs/NAME): decks, per-guidance parts, results.parquet, "
               "report.", required=True)  # fmt: skip
@click.option("--cases-per-state", "cases", type=int, default=4, show_default=True,
              help="Dispersed descents flown per handoff state.")  # fmt: skip
@click.option("--guidance", default="open", show_default=True,
              help="Guidance law flown: open (each deck's own open-loop controls) or a "
                   "closed-loop law of mplcli.mission.guided (an unknown name lists "
                   "them).")  # fmt: skip
@click.option(
    "--rate",
    "rate_hz",
    type=float,
    default=10.0,
    show_default=True,
    help="Guidance rate (Hz) of a closed-loop law (the open loop has none).",
)
@click.option("--firewire", "firewire_s", type=float,
              help="Fire the wire this many seconds after full inflation instead of at the "
                   "controls' t1 (replan only; the parafoil law loiters off the height it "
                   "does not need).")  # fmt: skip
@seed_option("Descent-dispersion seed: case j of state i is descent case i * 10^6 + j.")
@click.option(
    "--controls",
    "controls_source",
    default="bundled",
    show_default=True,
    help="Open-loop controls: 'bundled' (the generator shipped with mplcli) or a "
    "campaign directory (mplcli optimize -o) holding every state of STATES.",
)
@click.option(
    "--trajectories", is_flag=True, help="Also keep every case's records (trajectories.parquet)."
)
@click.option("--compare", type=click.Path(path_type=Path),
              help="Another closed-loop run directory of the same STATES, cases and seed "
                   "(other --controls, say): its guidances join the report, labelled "
                   "'G [DIR]'.")  # fmt: skip
@click.option("--dispersions", "dispersions_path", type=click.Path(path_type=Path),
              help="Descent-dispersions TOML (the truth environment, vehicle and navigation "
                   "errors) [default: the bundled descent_dispersions.toml].")  # fmt: skip
@click.option("--terrain", "terrain",
              help="The ground every state lands on: a deck terrain input ('synthetic "
                   "seed=N ...', 'grid FILE.npz', 'megdr ...'); the jettison fires 1,000 m "
                   "above it, the touchdown on it, and each row says whether it touched "
                   "down on a hazard.")  # fmt: skip
@click.option(
    "--terrain-per-state",
    is_flag=True,
    help="State i flies its own synthetic patch: --terrain's seed plus i.",
)
@click.option("--hazard-avoid", is_flag=True,
              help="At the jettison, move the powered descent's target to the nearest safe "
                   "spot it can reach (needs --terrain and a law with the powered phase); "
                   "flown as guidance G+avoid beside G.")  # fmt: skip
@hazard_map_options(
    "Hazard map: the safe set keeps this far (m) from every hazard (the navigation's "
    "3-sigma touchdown error)."
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
@workers_option("Parallel worker processes [default: the number of CPUs, at most the states].")
@force_option("Start over when -o holds a run with other options.")
@quiet_option()
@json_option("Print report.json on stdout instead of the report.")
def closed_loop(states: Path, output: Path, cases: int, guidance: str, rate_hz: float,
                firewire_s: float | None, seed: int, controls_source: str,
                trajectories: bool, compare: Path | None, dispersions_path: Path | None,
                terrain: str | None, terrain_per_state: bool, hazard_avoid: bool,
                footprint_m: float, slope_limit_deg: float, roughness_limit_m: float,
                margin_m: float, no_plots: bool, workers: int | None,
                force: bool, quiet: bool, as_json: bool) -> None:  # fmt: skip
    """Fly every handoff state of STATES (Parquet or CSV) through K dispersed descents
    (density, winds and gusts, canopy, mass, thrust, navigation) under a guidance law,
    and report the misses and touchdown speeds.

    Each state's open-loop deck (its controls from --controls) is flown as it is
    (--guidance open, the baseline) or under a closed-loop law. Finished states are
    written at once: an interrupted run resumes where it stopped when run again. Another
    --guidance in the same -o flies the same cases beside the first, and the report puts
    them side by side. Every option and input is checked before anything is written.
    """
    from mplcli.mission.closedloop import CASE_STRIDE, guidance_laws

    at_least("--cases-per-state", cases, 1)
    if cases > CASE_STRIDE:
        raise MplcliError(f"--cases-per-state must be <= {CASE_STRIDE}, got {cases}")
    at_least("--seed", seed, 0)
    at_least("--workers", workers, 1)
    positive("--rate", rate_hz)
    laws = guidance_laws()
    if guidance not in laws:
        raise MplcliError(f"--guidance {guidance!r}: expected one of {', '.join(laws)}")
    if firewire_s is not None:
        if guidance != "replan":
            raise MplcliError(f"--firewire is for --guidance replan (the parafoil law), "
                              f"not {guidance}")  # fmt: skip
        at_least("--firewire", firewire_s, 0.0)
    existing("STATES", states)
    from mplcli.generators.bundled import is_bundled

    if not is_bundled(controls_source) and not Path(controls_source).is_dir():
        raise MplcliError(f"--controls {controls_source}: no such campaign directory "
                          "(or give 'bundled')")  # fmt: skip
    from mplcli.pipeline.io import check_output

    check_output(output, "-o", kind="dir")
    if compare is not None and compare.resolve() == output.resolve():
        raise MplcliError(f"--compare {compare}: is -o itself (its guidances are in the "
                          "report already)")  # fmt: skip
    existing("--compare", compare, "dir")
    existing("--dispersions", dispersions_path)
    terrain_setup = _terrain_setup(terrain, terrain_per_state, hazard_avoid, guidance,
                                   footprint_m, slope_limit_deg, roughness_limit_m,
                                   margin_m)  # fmt: skip
    from mplcli.mission.dispersed import load_descent_dispersions

    dispersions = load_descent_dispersions(dispersions_path).with_seed(seed)
    params = {} if firewire_s is None else {"firewire_s": float(firewire_s)}
    _run(states, output, cases, guidance, rate_hz, params, seed, controls_source,
         trajectories, compare, dispersions, dispersions_path, no_plots, workers, force,
         quiet, as_json, terrain_setup)  # fmt: skip


@dataclass(frozen=True)
class TerrainSetup:
    """The run's ground (``--terrain``), per state or not, the hazard settings, and whether
    the guidance avoids the hazards."""

    terrain: str
    per_state: bool
    settings: HazardSettings
    avoid: bool

    def of_state(self, state: int) -> str:
        """State ``state``'s terrain text."""
        if not self.per_state:
            return self.terrain
        from mplcli.mission.hazards import state_terrain

        return state_terrain(self.terrain, state)

    def identity(self) -> dict[str, Any]:
        """What the root manifest records (every guidance flies the same ground)."""
        return {"terrain": self.terrain, "terrain_per_state": self.per_state,
                "hazards": dataclasses.asdict(self.settings)}  # fmt: skip


def _terrain_setup(terrain: str | None, per_state: bool, avoid: bool, guidance: str,
                   footprint_m: float, slope_limit_deg: float, roughness_limit_m: float,
                   margin_m: float) -> TerrainSetup | None:  # fmt: skip
    """Check the terrain options (before anything is written)."""
    if terrain is None:
        for flag, on in (("--terrain-per-state", per_state), ("--hazard-avoid", avoid)):
            if on:
                raise MplcliError(f"{flag} needs --terrain")
        return None
    from mplcli.environment.terrain.spec import parse_terrain

    words = terrain.split()
    if not words:
        raise MplcliError("--terrain: empty; give a terrain such as 'synthetic seed=1'")
    try:
        spec = parse_terrain(" ".join(words))
    except MplcliError as exc:
        raise MplcliError(f"--terrain {terrain!r}: {exc}") from None
    if per_state and spec.kind != "synthetic":
        raise MplcliError(f"--terrain-per-state needs a synthetic --terrain, not {spec.kind!r}")
    if avoid and guidance not in ("replan", "powered"):
        raise MplcliError(f"--hazard-avoid needs a guidance with the powered law (replan, "
                          f"powered), not {guidance}")  # fmt: skip
    settings = hazard_settings(footprint_m, slope_limit_deg, roughness_limit_m, margin_m)
    return TerrainSetup(" ".join(words), per_state, settings, avoid)


def _run(states: Path, output: Path, cases: int, guidance: str, rate_hz: float,
         params: dict[str, float], seed: int,
         controls_source: str, trajectories: bool, compare: Path | None,
         dispersions: DescentDispersions, dispersions_path: Path | None, no_plots: bool,
         workers: int | None, force: bool, quiet: bool, as_json: bool,
         ground: TerrainSetup | None = None) -> None:  # fmt: skip
    from mplcli.campaign.runner import states_digest
    from mplcli.handoff.states import load_states
    from mplcli.mission.closedloop import (
        FORMAT,
        OPEN,
        RunSpec,
        StateTask,
        case_index,
        check_resume,
        guided_text,
        run,
    )
    from mplcli.mission.dispersed import default_config_text
    from mplcli.mission.retarget import HazardTask
    from mplcli.pipeline.progress import compile_notice

    table, label = load_states(states)
    controls, target, controls_label = _controls(controls_source, table)
    terrains = None if ground is None else [ground.of_state(i) for i in range(len(table))]
    open_texts = _decks(table, controls, target, terrains)
    rate = None if guidance == OPEN else float(rate_hz)
    label_g = guidance + (AVOID_SUFFIX if ground is not None and ground.avoid else "")

    def hazards_of(name: str, state: int) -> HazardTask | None:
        if ground is None:
            return None
        return HazardTask(ground.of_state(state), ground.settings, name.endswith(AVOID_SUFFIX))

    config_text = (default_config_text() if dispersions_path is None
                   else dispersions_path.read_text(encoding="utf-8"))  # fmt: skip
    tasks = []
    for i, text in enumerate(open_texts):
        src = table["source_index"].iloc[i] if "source_index" in table else i
        name = f"state_{i:04d}.inp"
        flown = guided_text(text, name, guidance, rate_hz, params)
        tasks.append(StateTask(i, int(src), flown, name, tuple(case_index(i, j)
                                                              for j in range(cases)),
                               label_g, float("nan") if rate is None else rate, dispersions,
                               trajectories, hazards_of(label_g, i)))  # fmt: skip
    identity = {"format": FORMAT, "states_sha256": states_digest(table),
                "states_count": len(table), "cases_per_state": cases, "seed": seed,
                "controls": controls_label, "controls_sha256": _digest(*open_texts),
                "dispersions_sha256": _digest(config_text)}  # fmt: skip
    if ground is not None:
        identity.update(ground.identity())
    gident: dict[str, Any] = {
        "guidance": guidance,
        "rate_hz": rate,
        "params": params,
        "trajectories": trajectories,
    }
    if ground is not None and ground.avoid:
        gident["hazard_avoid"] = True
    n_workers = workers if workers is not None else min(os.cpu_count() or 1, len(tasks))
    spec = RunSpec(output, identity, gident, label_g, trajectories, n_workers, force,
                   not quiet, label, controls_label,
                   {"seed_derivation": "case j of state i: descent case i * 10^6 + j of "
                                       "the descent dispersions with seed --seed",
                    "dispersions": ("bundled" if dispersions_path is None
                                    else str(dispersions_path))})  # fmt: skip
    check_resume(spec)
    if compare is not None:
        check_compare(compare, identity)
    compile_notice(not quiet, compile_now=True)
    result = run(spec, tasks, dict(enumerate(open_texts)))
    meta = {"states": len(table), "cases_per_state": cases, "seed": seed,
            "controls": controls_label, "states_source": label}  # fmt: skip
    if ground is not None:
        meta.update(ground.identity())
    groups = report_groups(output, result.results, compare)
    summary = build_report(output, groups, meta, dispersions, not no_plots, hazards_of)
    if as_json:
        echo_json(summary)
        return
    click.echo((output / "report.txt").read_text(), nl=False)
    click.echo(f"{output}: {result.done_before + result.done_now}/{result.total} states under "
               f"{label_g} ({result.done_now} now) in {result.seconds:.1f} s")  # fmt: skip
