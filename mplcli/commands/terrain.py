"""``mplcli terrain``: the terrain under flown trajectories, and the topography sensor.

The command has two steps: it gets trajectories and the ground under them
(:func:`_source`: a deck flown here, or a trajectories table read), then writes its
products into ``-o DIR``: the topography sensor (:func:`_sensor_products`:
``sensor.parquet``, ``summary.json`` and the Figure-21-style plots) and, with
``--hazards``, the hazard map, its safe set and the reachable footprint from the first
trajectory's jettison (:func:`_hazard_products`: ``hazards.json``, ``hazards.png``).
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from mplcli.commands._options import (
    at_least,
    echo_json,
    fraction,
    hazard_map_options,
    hazard_settings,
    json_option,
    output_option,
    plain,
    positive,
    seed_option,
)
from mplcli.environment.terrain.hazard import HazardSettings
from mplcli.errors import MplcliError

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from mplcli.engine import Trajectory
    from mplcli.environment.terrain import Terrain
    from mplcli.environment.terrain.sensor import RadarAltimeter

#: The files the sensor product writes into ``-o DIR`` (the plots unless ``--no-plots``).
SENSOR_FILES = ("sensor.parquet", "summary.json")
SENSOR_PLOTS = ("deviation.png", "altimeter.png", "map.png")
#: The name of a run directory's trajectories table.
TRAJECTORIES = "trajectories.parquet"


@dataclass(frozen=True)
class Source:
    """What the command reads: trajectories (a flown one or a table), the ground under
    them, and how to name both."""

    trajectories: Trajectory | pd.DataFrame
    terrain: Terrain | str | None
    label: str
    terrain_text: str


def _is_table(path: Path) -> bool:
    return path.is_dir() or path.suffix.lower() == ".parquet"


def _run_terrain(run_dir: Path) -> str | None:
    """A campaign directory's ``[flight] terrain``, from its manifest (None: none)."""
    manifest = run_dir / "manifest.json"
    if not manifest.is_file():
        return None
    try:
        data = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise MplcliError(f"{manifest}: not a readable manifest ({exc})") from None
    flight = (data.get("config") or {}).get("flight") or {}
    text = flight.get("terrain") if isinstance(flight, dict) else None
    return text if isinstance(text, str) else None


def _read_table(source: Path, terrain: str | None, states: int) -> Source:
    import pandas as pd

    path = source / TRAJECTORIES if source.is_dir() else source
    if not path.is_file():
        raise MplcliError(f"{source}: no {TRAJECTORIES} in this directory (expected a "
                          "campaign or closed-loop run directory)")  # fmt: skip
    if terrain is None and source.is_dir():
        terrain = _run_terrain(source)
    if terrain is None:
        raise MplcliError(
            f"{source}: a trajectories table does not say what ground it flew over: give "
            "--terrain SPEC (e.g. --terrain 'synthetic seed=3')"
        )
    try:
        table = pd.read_parquet(path)
    except (OSError, ValueError) as exc:
        raise MplcliError(f"{path}: not a readable Parquet table ({exc})") from None
    from mplcli.mission.altimetry import tracks

    found = len(tracks(table))
    what = f"{min(states, found)} of {found} trajectories of {path}"
    return Source(table, terrain, what, terrain)


def _fly_deck(deck: Path, terrain: str | None) -> Source:
    from mplcli.deck import load_deck, with_overrides
    from mplcli.engine import compile_deck, fly
    from mplcli.environment.terrain.spec import load_terrain, parse_terrain
    from mplcli.pipeline.progress import compile_notice
    from mplcli.targeting import flight_deck

    if not deck.is_file():
        raise MplcliError(f"{deck}: no such deck file")
    parsed = load_deck(str(deck))
    if terrain is not None:
        parsed = with_overrides(parsed, [f"terrain='{terrain}'"])
    parsed = flight_deck(parsed)
    program = compile_deck(parsed)
    text, base = "", Path(".")
    for ev in parsed.events:
        if "terrain" in ev.inputs:
            text = str(ev.inputs["terrain"])
            loc = ev.input_locs.get("terrain")
            base = Path(loc.file).parent if loc is not None else deck.parent
            break
    re_rp = []
    for key in ("re", "rp"):
        try:
            re_rp.append(program.value(key))
        except MplcliError:
            from mplcli.environment.geodesy import RE_M, RP_M

            re_rp.append(RE_M if key == "re" else RP_M)
    ground = load_terrain(parse_terrain(text, base), *re_rp)  # None: the flat ground at altref
    compile_notice()
    traj = fly(program)
    return Source(traj, ground, f"{deck} (status {traj.status})", text or "flat")


def _source(source: Path, terrain: str | None, states: int) -> Source:
    """The trajectories and their ground: a deck file is flown (``terrain`` replacing its
    ``terrain`` input), a Parquet table or a run directory's table read."""
    if not source.exists():
        raise MplcliError(f"{source}: no such deck, trajectories table or run directory")
    if _is_table(source):
        return _read_table(source, terrain, states)
    return _fly_deck(source, terrain)


def _stats(rows: pd.DataFrame) -> dict[str, Any]:
    import numpy as np

    status = rows["status"].astype(str)
    ok = status == "ok"
    err = (rows["measured_m"] - rows["true_range_m"]) / rows["true_range_m"]
    err = err[ok & np.isfinite(err)]
    dev = rows["deviation_m"].to_numpy(float)
    finite = dev[np.isfinite(dev)]
    return {
        "samples": int(len(rows)),
        "readings": int(ok.sum()),
        "dropouts": int((status == "dropout").sum()),
        "out_of_gate": int(status.isin(["below_min_range", "above_max_range"]).sum()),
        "no_ground": int((status == "no_ground").sum()),
        "relative_error_mean": float(err.mean()) if len(err) else None,
        "relative_error_std": float(err.std(ddof=1)) if len(err) > 1 else None,
        "deviation_min_m": float(finite.min()) if finite.size else None,
        "deviation_max_m": float(finite.max()) if finite.size else None,
        "deviation_std_m": float(finite.std()) if finite.size else None,
        "final_hagl_m": float(rows["hagl_m"].iloc[-1]),
    }


def _summary(table: pd.DataFrame, src: Source, altimeter: RadarAltimeter,
             seed: int) -> dict[str, Any]:  # fmt: skip
    keys = [c for c in ("guidance", "state_id", "state", "case") if c in table.columns]
    per = []
    for _, rows in table.groupby("trajectory", sort=True):
        first = rows.iloc[0]
        per.append({"trajectory": int(first["trajectory"]),
                    **{k: first[k] for k in keys}, **_stats(rows)})  # fmt: skip
    return {
        "source": src.label,
        "terrain": src.terrain_text,
        "mean_surface_m": table.attrs.get("mean_surface_m"),
        "seed": seed,
        "altimeter": altimeter.to_dict(),
        "trajectories": per,
    }


def format_summary(summary: dict[str, Any]) -> str:
    """The text the command prints: one line per trajectory."""
    lines = [f"mplcli terrain: {summary['source']}",
             f"terrain {summary['terrain']!r}, mean surface "
             f"{summary['mean_surface_m']:.1f} m above the spheroid", "",
             f"{'traj':>4} {'samples':>8} {'readings':>8} {'dropouts':>8} {'gated':>6} "
             f"{'no ground':>9} {'error mean %':>12} {'error sd %':>10} "
             f"{'deviation min..max m':>21}"]  # fmt: skip

    def pct(v: float | None) -> str:
        return "-" if v is None else f"{100.0 * v:.3f}"

    for t in summary["trajectories"]:
        dev = ("-" if t["deviation_min_m"] is None
               else f"{t['deviation_min_m']:.1f}..{t['deviation_max_m']:.1f}")  # fmt: skip
        lines.append(f"{t['trajectory']:>4} {t['samples']:>8} {t['readings']:>8} "
                     f"{t['dropouts']:>8} {t['out_of_gate']:>6} {t['no_ground']:>9} "
                     f"{pct(t['relative_error_mean']):>12} {pct(t['relative_error_std']):>10} "
                     f"{dev:>21}")  # fmt: skip
    return "\n".join(lines) + "\n"


def _sensor_products(
    output: Path, src: Source, altimeter: RadarAltimeter, seed: int, states: int,
    mean_m: float | None, plots: bool,
) -> tuple[dict[str, Any], list[Path]]:  # fmt: skip
    """The topography sensor along the trajectories: computed in full, then written."""
    import pandas as pd

    from mplcli.mission.altimetry import DEFAULT_ALTREF_M, record_sensor, resolve_terrain
    from mplcli.pipeline.io import json_bytes, parquet_bytes

    trajectories = src.trajectories
    altref = (DEFAULT_ALTREF_M if isinstance(trajectories, pd.DataFrame)
              else float(trajectories.target[2]))  # fmt: skip
    ground = resolve_terrain(src.terrain, altref)
    table = record_sensor(trajectories, ground, altimeter, seed, states, mean_m)
    summary = _summary(table, src, altimeter, seed)
    meta = {
        "mplcli.terrain": src.terrain_text,
        "mplcli.altimeter": json.dumps(altimeter.to_dict()),
        "mplcli.seed": str(seed),
        "mplcli.mean_surface_m": repr(table.attrs["mean_surface_m"]),
    }
    files = {"sensor.parquet": parquet_bytes(table, meta),
             "summary.json": json_bytes(plain(summary))}  # fmt: skip
    if plots:
        from mplcli.plots.terrain import altimeter_png, deviation_png, map_png

        title = f"terrain {src.terrain_text!r}"
        files["deviation.png"] = deviation_png(table, title)
        files["altimeter.png"] = altimeter_png(table, altimeter.noise_fraction, title)
        files["map.png"] = map_png(table, ground, title=title)
    from mplcli.pipeline.io import write_bytes_atomic

    output.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in files.items():
        write_bytes_atomic(data, output / name, name)
        written.append(output / name)
    return summary, written


def _hazard_products(src: Source, settings: HazardSettings, half_size_m: float,
                     plots: bool) -> tuple[dict[str, Any], dict[str, bytes]]:  # fmt: skip
    """The hazard map around the first trajectory's end (a flown deck: its target), its
    safe set, and the reachable footprint from where the trajectory comes down through
    1,000 m above the ground, with the nearest safe spot in it: computed, not written."""
    import numpy as np

    from mplcli.environment.terrain.hazard import hazard_map
    from mplcli.mission.altimetry import DEFAULT_ALTREF_M, resolve_terrain, tracks
    from mplcli.mission.hazards import choose_target, track_footprint
    from mplcli.pipeline.io import json_bytes

    trajectories = src.trajectories
    key, rows = tracks(trajectories)[0]
    if hasattr(trajectories, "target"):
        lon0, lat0, alt0 = (float(v) for v in trajectories.target)
    else:
        lat0, lon0 = float(rows["gdlat"].iloc[-1]), float(rows["long"].iloc[-1])
        alt0 = math.nan
    ground = resolve_terrain(src.terrain, DEFAULT_ALTREF_M if math.isnan(alt0) else alt0)
    try:
        alt_ground = float(ground.height_above_spheroid_m(np.array(lat0), np.array(lon0)))
    except MplcliError as exc:
        raise MplcliError(f"--hazards: the terrain has no height at the landing point "
                          f"({lat0:g} N, {lon0:g} E): {exc}") from None  # fmt: skip
    target = (lat0, lon0, alt_ground)
    hmap = hazard_map(ground, settings, centre=(lat0, lon0), half_size_m=half_size_m,
                      spacing_m=2.0)  # fmt: skip
    found = track_footprint(rows, ground, target, hmap)
    summary: dict[str, Any] = {
        "trajectory": {str(k): v for k, v in key.items()},
        "centre": {"lat_deg": lat0, "lon_deg": lon0, "alt_m": alt_ground},
        "settings": dataclasses.asdict(settings),
        "nodes": int(hmap.unsafe.size), "spacing_m": hmap.spacing_m,
        "percent_unsafe": 100.0 * float(hmap.unsafe.mean()),
        "percent_safe": 100.0 * float(hmap.safe.mean()),
        "target_safe": bool(hmap.is_safe(lat0, lon0)),
        "footprint": None, "chosen": None,
    }  # fmt: skip
    reach = np.zeros(hmap.unsafe.shape, dtype=bool)
    kite = None
    chosen = None
    if found is not None:
        fp, state = found
        reach = fp.contains(hmap.north_m[:, None], hmap.east_m[None, :])
        kite = fp.corners()
        pick = choose_target(hmap, ground, fp.model, state, target)
        summary["footprint"] = {
            "from": {"lat_deg": state.lat_deg, "lon_deg": state.lon_deg,
                     "alt_m": state.alt_m, "velocity_ned_mps": [state.vn, state.ve, state.vd],
                     "weight_n": state.weight_n, "wprop_n": state.wprop_n},
            "tgo_s": fp.tgo_s, "budget_n": fp.budget_n,
            "kite_north_east_m": kite.tolist(),
            "percent_of_map_reachable": 100.0 * float(reach.mean()),
        }  # fmt: skip
        if pick.found:
            chosen = (pick.north_m, pick.east_m)
            summary["chosen"] = {"lat_deg": pick.lat_deg, "lon_deg": pick.lon_deg,
                                 "alt_m": pick.alt_m, "moved_m": pick.moved_m}  # fmt: skip
    files = {"hazards.json": json_bytes(plain(summary))}
    if plots:
        from mplcli.environment.geodesy import tangent_offsets
        from mplcli.plots.terrain import hazard_png

        north, east = tangent_offsets(rows["gdlat"].to_numpy(float),
                                      rows["long"].to_numpy(float), lat0, lon0)  # fmt: skip
        files["hazards.png"] = hazard_png(hmap, reach, kite, (north, east), (0.0, 0.0), chosen,
                                          f"terrain {src.terrain_text!r}")  # fmt: skip
    return summary, files


@click.command("terrain")
@click.argument("source", type=click.Path(path_type=Path))
@output_option("Directory to write (runs/NAME): sensor.parquet, summary.json and the plots "
               "deviation.png, altimeter.png, map.png.", required=True)  # fmt: skip
@click.option("--terrain", "terrain", metavar="SPEC",
              help="The ground, as a deck's terrain input ('synthetic seed=3', 'flat "
                   "level=2400', 'megdr FILE lat=S,N lon=W,E', 'grid FILE.npz'): for a deck "
                   "it replaces the deck's own; a table needs it unless its run directory's "
                   "manifest names one.")  # fmt: skip
@click.option(
    "-n",
    "--states",
    "states",
    type=int,
    default=3,
    show_default=True,
    help="Read the first N trajectories of a table (a deck is flown once).",
)
@seed_option("Seeds the noise and dropouts: trajectory k reads with SeedSequence(seed, "
             "spawn_key=(k,)).")  # fmt: skip
@click.option(
    "--rate",
    "rate_hz",
    type=float,
    default=20.0,
    show_default=True,
    help="Readings per second (0: one reading per trajectory row).",
)
@click.option(
    "--beam",
    "beam_deg",
    type=float,
    default=3.0,
    show_default=True,
    help="Beam half-angle about the local vertical (deg).",
)
@click.option(
    "--noise",
    "noise",
    type=float,
    default=0.01,
    show_default=True,
    help="One-sigma range noise as a fraction of the range.",
)
@click.option(
    "--dropout",
    "dropout",
    type=float,
    default=0.02,
    show_default=True,
    help="Probability that a reading inside the range gate drops out.",
)
@click.option(
    "--min-range",
    "min_range",
    type=float,
    default=1.0,
    show_default=True,
    help="Shortest range the sensor reads (m).",
)
@click.option(
    "--max-range",
    "max_range",
    type=float,
    default=10000.0,
    show_default=True,
    help="Longest range the sensor reads (m).",
)
@click.option("--return", "return_mode", type=click.Choice(["first", "mean"]), default="first",
              show_default=True,
              help="The range the beam returns: the nearest footprint point (first) or the "
                   "footprint's mean height along the beam (mean).")  # fmt: skip
@click.option("--mean-surface", "mean_m", type=float, default=None,
              help="The mean surface the deviation is measured from (m above the spheroid) "
                   "[default: the terrain grid's mean height].")  # fmt: skip
@click.option("--hazards", is_flag=True,
              help="Also write hazards.json and hazards.png: the hazard map around the first "
                   "trajectory's end, its safe set, and the footprint the powered descent "
                   "can reach from 1,000 m above the ground.")  # fmt: skip
@hazard_map_options("Hazard map: the safe set keeps this far (m) from every hazard.")
@click.option(
    "--hazard-window",
    "window_m",
    type=float,
    default=600.0,
    show_default=True,
    help="Hazard map: half-size (m) of the square drawn around the landing point.",
)
@click.option("--no-plots", is_flag=True, help="Skip the PNG figures.")
@json_option("Print summary.json on stdout instead of the table.")
def terrain(
    source: Path, output: Path, terrain: str | None, states: int, seed: int,
    rate_hz: float, beam_deg: float, noise: float, dropout: float, min_range: float,
    max_range: float, return_mode: str, mean_m: float | None, hazards: bool,
    footprint_m: float, slope_limit_deg: float, roughness_limit_m: float, margin_m: float,
    window_m: float, no_plots: bool, as_json: bool,
) -> None:  # fmt: skip
    """Record a radar altimeter (the topography sensor) along trajectories over a terrain,
    and plot the terrain below them, as the seed's Figure 21.

    SOURCE is a deck (flown here, over --terrain if given), a trajectories table (Parquet:
    mplcli run -o, a campaign's or a closed-loop run's trajectories.parquet), or a
    campaign or closed-loop run directory (its trajectories.parquet; a campaign's
    [flight] terrain is the default ground). Writes into -o: sensor.parquet (one row per
    reading: true height above the ground, measured range, dropout, status, footprint,
    distance to go, the terrain's deviation from its mean surface), summary.json and the
    plots deviation.png, altimeter.png and map.png; with --hazards also hazards.json and
    hazards.png. Everything is checked, flown and drawn before anything is written.
    """
    from mplcli.environment.terrain.sensor import RadarAltimeter
    from mplcli.environment.terrain.spec import parse_terrain
    from mplcli.pipeline.io import check_output

    at_least("-n/--states", states, 1)
    at_least("--seed", seed, 0)
    at_least("--rate", rate_hz, 0)
    if not (0.0 <= beam_deg < 90.0):
        raise MplcliError(f"--beam must be in [0, 90) deg, got {beam_deg:g}")
    at_least("--noise", noise, 0)
    fraction("--dropout", dropout)
    at_least("--min-range", min_range, 0)
    positive("--max-range", max_range)
    if not max_range > min_range:
        raise MplcliError(f"--max-range ({max_range:g}) must be above --min-range "
                          f"({min_range:g})")  # fmt: skip
    if mean_m is not None and not math.isfinite(mean_m):
        raise MplcliError(f"--mean-surface must be a finite height, got {mean_m:g}")
    if terrain is not None:
        try:
            parse_terrain(terrain)
        except MplcliError as exc:
            raise MplcliError(f"--terrain {terrain!r}: {exc}") from None
    settings = None
    if hazards:
        settings = hazard_settings(footprint_m, slope_limit_deg, roughness_limit_m, margin_m)
        positive("--hazard-window", window_m)
    check_output(output, "-o", kind="dir")
    altimeter = RadarAltimeter(
        beam_half_angle_deg=beam_deg, noise_fraction=noise, min_range_m=min_range,
        max_range_m=max_range, dropout_probability=dropout,
        rate_hz=rate_hz if rate_hz > 0 else None, return_mode=return_mode,
    )  # fmt: skip
    src = _source(source, terrain, states)
    hazard_files: dict[str, bytes] = {}
    hazard_summary = None
    if settings is not None:
        hazard_summary, hazard_files = _hazard_products(src, settings, window_m, not no_plots)
    summary, written = _sensor_products(output, src, altimeter, seed, states, mean_m,
                                        not no_plots)  # fmt: skip
    from mplcli.pipeline.io import write_bytes_atomic

    for name, data in hazard_files.items():
        write_bytes_atomic(data, output / name, name)
        written.append(output / name)
    if as_json:
        echo_json(summary if hazard_summary is None else {**summary, "hazards": hazard_summary})
        return
    click.echo(format_summary(summary), nl=False)
    if hazard_summary is not None:
        click.echo(format_hazards(hazard_summary), nl=False)
    click.echo(f"wrote {', '.join(str(p) for p in written)}")


def format_hazards(summary: dict[str, Any]) -> str:
    """The hazard product's lines for the terminal."""
    s = summary["settings"]
    lines = [f"hazard map: {summary['nodes']} nodes at {summary['spacing_m']:g} m; slope > "
             f"{s['slope_limit_deg']:g} deg or roughness > {s['roughness_limit_m']:g} m over "
             f"{s['footprint_m']:g} m: {summary['percent_unsafe']:.1f} % hazards, "
             f"{summary['percent_safe']:.1f} % safe (margin {s['margin_m']:g} m); the "
             f"landing point is {'safe' if summary['target_safe'] else 'not safe'}"]  # fmt: skip
    fp = summary["footprint"]
    if fp is None:
        lines.append("footprint: the trajectory never comes down to 1,000 m above the ground")
    else:
        lines.append(f"footprint from 1,000 m above the ground: time-to-go {fp['tgo_s']:.1f} s, "
                     f"{fp['percent_of_map_reachable']:.1f} % of the map reachable")  # fmt: skip
        chosen = summary["chosen"]
        lines.append("nearest safe reachable spot: none" if chosen is None else
                     f"nearest safe reachable spot: {chosen['moved_m']:.1f} m from the "
                     "landing point")  # fmt: skip
    return "\n".join(lines) + "\n"
