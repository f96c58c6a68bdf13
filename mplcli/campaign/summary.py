"""What ``mplcli report`` says about a campaign: Table 3, touchdown and propellant statistics,
the worst states and why, each with a reachability check.

Reachability, for the states that miss. Two ways a target can be out of reach:

- *too far*: farther than a straight glide can get. Banking tilts the parafoil's lift
  (L/D = 1) off the vertical, so a turn shortens the distance flown per metre of altitude
  and sinks faster; the earliest firewire (the lower bound of ``t1``) gives the most glide
  altitude. :func:`straight_glide_reach` flies that glide (every bank zero) to the
  jettison; the powered descent adds at most what it can divert.
- *overshot*: the ballistic chute carries the lander 2.5-4 km along its handoff velocity
  before the earliest firewire, and turning back at the 60 deg bank limit costs most of
  the altitude left. :func:`closest_glide` searches the glide controls alone (a PSO in 10
  dimensions on one smooth objective: the jettison point's distance to the target); when
  even that ends farther from the target than the longest powered divert any state of the
  campaign flew (:func:`powered_travel_m`), the target is out of reach.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mplcli.errors import MplcliError

#: The seed's Table 3 (76 states): share of trajectories meeting each criterion, percent.
SEED_TABLE3: dict[str, float] = {"<= 10 m": 86.8, "<= 100 m": 89.5, "<= 1 km": 93.4, "> 1 km": 6.6}
#: Mars weight-to-mass factor of the deck (N per kg).
GO = 3.718
#: The controls that shape the glide (everything before the jettison).
GLIDE_CONTROLS = ("t1", "t2", "t3", "t4", "b1", "b2", "b3", "br1", "br2", "br3")
#: Powered divert assumed when a campaign's own longest one is not known (m).
POWERED_REACH_M = 2000.0


def load_run(run_dir: str | Path) -> dict[str, Any]:
    """The collated files of a campaign directory (``results`` may be empty)."""
    run = Path(run_dir)
    if not (run / "manifest.json").is_file():
        raise MplcliError(f"{run}: not a campaign directory (no manifest.json)")
    import json

    out: dict[str, Any] = {"manifest": json.loads((run / "manifest.json").read_text())}
    for key, name in (
        ("results", "results.parquet"),
        ("trajectories", "trajectories.parquet"),
        ("convergence", "convergence.parquet"),
    ):
        path = run / name
        out[key] = pd.read_parquet(path) if path.is_file() else pd.DataFrame()
    if out["results"].empty:
        raise MplcliError(f"{run}: no finished states yet (results.parquet is empty or missing)")
    return out


def table3(results: pd.DataFrame) -> pd.DataFrame:
    """Counts and shares of states by miss distance, beside the seed's Table 3 row."""
    miss = results["miss_distance_m"].to_numpy(float)
    n = miss.size
    counts = {
        "<= 10 m": int(np.sum(miss <= 10.0)),
        "<= 100 m": int(np.sum(miss <= 100.0)),
        "<= 1 km": int(np.sum(miss <= 1000.0)),
        "> 1 km": int(np.sum(miss > 1000.0)),
    }
    return pd.DataFrame(
        {
            "criterion": list(counts),
            "count": list(counts.values()),
            "share_pct": [100.0 * c / n for c in counts.values()],
            "seed_share_pct": [SEED_TABLE3[k] for k in counts],
        }
    )


def _stats(values: np.ndarray) -> dict[str, float]:
    return {
        "mean": float(np.mean(values)),
        "median": float(np.median(values)),
        "p90": float(np.percentile(values, 90)),
        "min": float(np.min(values)),
        "max": float(np.max(values)),
    }


def summarize(results: pd.DataFrame, manifest: Mapping[str, Any], worst: int = 5) -> dict[str, Any]:
    """Everything the report prints, as JSON-able data."""
    miss = results["miss_distance_m"].to_numpy(float)
    speed = results["touchdown_speed_mps"].to_numpy(float)
    goal = (miss <= 10.0) & (speed <= 1.0)
    prop = results["propellant_used_n"].to_numpy(float)
    order = np.argsort(-miss, kind="stable")[:worst]
    worst_rows = []
    for i in order:
        r = results.iloc[int(i)]
        worst_rows.append(
            {
                "state_id": int(r["state_id"]),
                "source_index": int(r["source_index"]),
                "miss_distance_m": float(r["miss_distance_m"]),
                "touchdown_speed_mps": float(r["touchdown_speed_mps"]),
                "flight_status": str(r["flight_status"]),
                "stop_reason": str(r["stop_reason"]),
                "why": str(r["why"]) or _why_not(r),
            }
        )
    return {
        "run": {
            "states": int(len(results)),
            "expected": int(manifest["states"]["count"]),
            "status": manifest.get("status"),
            "seed": manifest.get("seed"),
            "particles": manifest["config"]["pso"]["particles"],
            "epochs": manifest["config"]["pso"]["epochs"],
            "wall_seconds_last_run": manifest.get("wall_seconds_last_run"),
            "state_seconds_total": float(results["seconds"].sum()),
            "evaluations_total": int(results["evaluations"].sum()),
        },
        "table3": table3(results).to_dict("records"),
        "goal": {
            "criterion": "miss <= 10 m and touchdown speed <= 1 m/s",
            "count": int(goal.sum()),
            "share_pct": 100.0 * float(goal.mean()),
        },
        "touchdown_speed_mps": _stats(speed),
        "propellant_used_n": _stats(prop),
        "propellant_used_kg": _stats(prop / GO),
        "worst": worst_rows,
    }


def _why_not(row: pd.Series) -> str:
    if row["miss_distance_m"] <= 10.0 and row["touchdown_speed_mps"] <= 1.0:
        return "on target"
    return f"no penalty: the search ended ({row['stop_reason']}) before reaching the goal"


def straight_glide_reach(state: Mapping[str, float], config: Any) -> dict[str, float]:
    """A straight glide with the earliest firewire, flown (see the module docstring).

    Returns ``target_distance_m`` (handoff point to target, horizontal),
    ``target_ahead_m`` (the target's coordinate along the handoff velocity's azimuth: how
    far ahead of the handoff it lies; negative: behind), ``firewire_ahead_m`` (the same
    coordinate of the earliest firewire point: how far the ballistic chute carries the
    lander before the parafoil can steer) and ``reach_m`` (handoff point to the straight
    glide's jettison point: the farthest the glide can go).
    """
    from mplcli.campaign.controls import NAMES, control_space, render_state_text
    from mplcli.campaign.cost import local_offsets_m
    from mplcli.deck import parse_text
    from mplcli.engine import compile_deck, fly

    lower, upper = control_space(config.bounds).arrays()
    x = 0.5 * (lower + upper)
    idx = {n: i for i, n in enumerate(NAMES)}
    x[idx["t1"]] = lower[idx["t1"]]
    for name in ("b1", "b2", "b3", "br1", "br2", "br3"):
        x[idx[name]] = 0.0
    flown = fly(compile_deck(parse_text(render_state_text(state, x, config.target), "reach.inp")))
    az = math.radians(state["azvelr"])

    def offsets(at: Mapping[str, float]) -> tuple[float, float]:
        n, e = local_offsets_m(np.array([at["gdlat"]]), np.array([at["long"]]), config.target)
        return float(n[0]), float(e[0])

    n0, e0 = offsets(state)

    def ahead(at: Mapping[str, float] | None) -> float:
        if at is None:
            return 0.0
        n, e = offsets(at)
        return (n - n0) * math.cos(az) + (e - e0) * math.sin(az)

    jett = flown.state_at(250.0)
    reach = 0.0
    if jett is not None:
        jn, je = offsets(jett)
        reach = math.hypot(jn - n0, je - e0)
    return {
        "target_distance_m": math.hypot(n0, e0),
        "target_ahead_m": -n0 * math.cos(az) - e0 * math.sin(az),
        "firewire_ahead_m": ahead(flown.state_at(25.0)),
        "reach_m": reach,
    }


def closest_glide(
    state: Mapping[str, float], config: Any, epochs: int = 150, seed: int = 0
) -> dict[str, float]:
    """The closest the parafoil can bring the lander to the target: a PSO over the glide
    controls alone (t1-t4, b1-b3, br1-br3, within their bounds) minimizing the horizontal
    distance from the jettison point to the target, 24 particles x ``epochs``.

    A far simpler search than the campaign's (10 dimensions, one smooth objective), so when
    even it ends far from the target, the target is beyond the glide; the powered descent
    can then only add what it can fly (compare :func:`powered_travel_m`). Returns
    ``closest_m``, the jettison distance found, and ``evaluations``.
    """
    from mplcli.campaign.controls import NAMES, control_space, deck_targets
    from mplcli.campaign.cost import local_offsets_m
    from mplcli.campaign.problem import state_program
    from mplcli.engine import layout as L
    from mplcli.engine import run_kernel
    from mplcli.pso import PSOOptions, optimize

    lower, upper = control_space(config.bounds).arrays()
    glide = np.array([i for i, n in enumerate(NAMES) if n in GLIDE_CONTROLS])
    base = 0.5 * (lower + upper)
    program = state_program(state, config)
    cols = np.array([program.column_of(k) for k in deck_targets()])
    e = [ev.number for ev in program.events].index(250.0)

    def cost(x: np.ndarray) -> np.ndarray:
        full = np.tile(base, (x.shape[0], 1))
        full[:, glide] = x
        values = np.tile(program.values, (x.shape[0], 1))
        values[:, cols] = full
        batch = run_kernel(program, values, record=False)
        rows = batch.event_row[:, e]
        out = np.full(x.shape[0], 1e12)
        ok = rows >= 0
        at = batch.records[batch.offsets[:-1][ok] + rows[ok]]
        north, east = local_offsets_m(at[:, L.O_GDLAT], at[:, L.O_LONG], config.target)
        out[ok] = np.hypot(north, east)
        return out

    opts = PSOOptions(
        dims=len(glide),
        particles=24,
        max_epochs=epochs,
        variant="clerc",
        lower=tuple(lower[glide]),
        upper=tuple(upper[glide]),
        max_velocity=tuple(0.2 * (upper - lower)[glide]),
        track=False,
    )
    result = optimize(cost, opts, rng=seed)
    return {"closest_m": float(result.best_value), "evaluations": float(result.evaluations)}


def powered_travel_m(trajectories: pd.DataFrame, target: Mapping[str, float]) -> float:
    """Largest horizontal distance between jettison and touchdown in a campaign's best
    trajectories (how far the powered descent moved the lander)."""
    from mplcli.campaign.cost import local_offsets_m

    longest = 0.0
    for _sid, traj in trajectories.groupby("state_id"):
        jett = traj[traj["event"] >= 250.0]
        if jett.empty:
            continue
        north, east = local_offsets_m(jett["gdlat"].to_numpy(), jett["long"].to_numpy(), target)
        longest = max(longest, float(np.hypot(north[-1] - north[0], east[-1] - east[0])))
    return longest


def reach_verdict(reach: Mapping[str, float]) -> str:
    """``too far``, ``out of reach`` (closest glide + longest powered divert > 10 m) or
    ``reachable`` (the search fell short)."""
    travel = reach.get("powered_travel_m", POWERED_REACH_M)
    if reach["target_distance_m"] > reach["reach_m"] + travel:
        return "too far"
    if "closest_m" in reach and reach["closest_m"] - travel > 10.0:
        return "out of reach"
    return "reachable"


def _reach_text(reach: Mapping[str, float]) -> str:
    km = 1000.0
    text = (
        f"\n      target {reach['target_distance_m'] / km:.2f} km from the handoff, "
        f"{abs(reach['target_ahead_m']) / km:.2f} km "
        f"{'ahead' if reach['target_ahead_m'] >= 0 else 'behind'} along its velocity; the "
        f"ballistic chute carries the lander {reach['firewire_ahead_m'] / km:.2f} km ahead "
        f"before the earliest firewire; straight-glide reach {reach['reach_m'] / km:.2f} km"
    )
    if "closest_m" in reach:
        text += (
            f"\n      closest glide (PSO on the glide controls alone): jettison "
            f"{reach['closest_m'] / km:.2f} km from the target; longest powered divert in "
            f"this campaign {reach['powered_travel_m'] / km:.2f} km"
        )
    return text + f": {reach_verdict(reach)}"


def format_report(summary: Mapping[str, Any]) -> str:
    """The report as text."""
    run = summary["run"]
    lines = [
        f"campaign: {run['states']}/{run['expected']} states ({run['status']}), seed "
        f"{run['seed']}, {run['particles']} particles x up to {run['epochs']} epochs, "
        f"{run['evaluations_total']} trajectories flown",
        "",
        "Table 3: distance to target   this run         seed (76 states)",
    ]
    for row in summary["table3"]:
        lines.append(
            f"  {row['criterion']:<28}{row['share_pct']:6.1f} % ({row['count']:3d})"
            f"    {row['seed_share_pct']:5.1f} %"
        )
    g = summary["goal"]
    lines += [
        f"  goal: {g['criterion']}: {g['share_pct']:.1f} % ({g['count']})",
        "",
    ]
    for key, unit in (("touchdown_speed_mps", "m/s"), ("propellant_used_kg", "kg")):
        s = summary[key]
        lines.append(
            f"{key.replace('_', ' ')}: mean {s['mean']:.3g} {unit}, median "
            f"{s['median']:.3g}, p90 {s['p90']:.3g}, max {s['max']:.3g}"
        )
    lines += ["", "worst states:"]
    for w in summary["worst"]:
        reach = w.get("reach")
        extra = _reach_text(reach) if reach is not None else ""
        lines.append(
            f"  state {w['state_id']:3d} (source {w['source_index']}): miss "
            f"{w['miss_distance_m']:.3g} m at {w['touchdown_speed_mps']:.3g} m/s, "
            f"{w['flight_status']}, {w['why']}{extra}"
        )
    return "\n".join(lines)
