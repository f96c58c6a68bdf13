"""The scenario study's table for docs/results.md: ``scenarios_table(runs_dir) -> str``.

``runs_dir`` is an ``mplcli scenarios -o`` directory (``scripts/scenarios.sh`` writes
``runs/scenarios``). A finished study is read from its ``scenarios.parquet``; one still
running (or stopped) from its part files, so the table says what finished. The hover's
part 2 is counted twice: over every state it ran on, then over those its propellant can
reach at all (:func:`mplcli.mission.scenarios.hover_reach`, physics alone).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

#: The seed's figures beside each part (Table 2 and the Scenario Study's text).
SEED = {
    "baseline": "targeted (no count given); about 210 N of propellant",
    "chute_thrust": "216 / 235 (92 %), with first guesses",
    "chute_thrust_plain": "random first guesses: too difficult for POST",
    "hover1": "234 / 235 (99 %)",
    "hover2": "180 / 234 (76 %)",
    "oneturn": "fewer than all (no count given)",
}
#: The decks' propellant at handoff and weight after the chute is jettisoned (N).
PROPELLANT_N = 372.0
MISS_GOAL_M = 100.0


def read_rows(runs_dir: Path) -> pd.DataFrame:
    """The study's rows: its collated table, or its part files while it is unfinished."""
    runs_dir = Path(runs_dir)
    table = runs_dir / "scenarios.parquet"
    parts = sorted((runs_dir / "parts").glob("*.parquet"))
    if table.exists() and (not parts or table.stat().st_mtime >= parts[-1].stat().st_mtime):
        frame = pd.read_parquet(table)
        if len(frame) or not parts:
            return frame
    if not parts:
        return pd.DataFrame()
    return pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)


def hover2_reach(rows: pd.DataFrame) -> pd.Series:
    """Per hover-2 row (by state): its start's offset over the reach bound of its
    propellant (> 1: out of reach whatever the controls; see ``hover_reach``)."""
    from mplcli.mission.scenarios import TURN_WEIGHT_N, hover_reach

    part1 = rows[rows["part"] == "hover1"].set_index("state")
    out = {}
    for state, r in part1.iterrows():
        used = float(r["propellant_used_n"])
        if not math.isfinite(used):
            continue
        reach = hover_reach(TURN_WEIGHT_N - used, PROPELLANT_N - used)
        out[state] = float(r["miss_m"]) / reach.bound_m
    return pd.Series(out, dtype=float)


def holding_km(rows: pd.DataFrame) -> float:
    """The median over the hovers of ``hover_reach``'s ``holding_m`` (km)."""
    from mplcli.mission.scenarios import TURN_WEIGHT_N, hover_reach

    used = rows.loc[rows["part"] == "hover1", "propellant_used_n"].dropna()
    reach = [hover_reach(TURN_WEIGHT_N - u, PROPELLANT_N - u).holding_m for u in used]
    return float(np.median(reach)) / 1e3 if reach else math.nan


def _pct(k: int, n: int) -> str:
    return f"{k} / {n} ({100.0 * k / n:.0f} %)" if n else "-"


def scenarios_table(runs_dir: Path | str) -> str:
    """A markdown table of the study in ``runs_dir``: per part, states converged beside
    the seed's, those converged within 100 m of the target, dry touchdowns, mean flights
    and seconds per state; the hover's part 2 also over its reachable states; then the
    study's wall time and, when it ran, the PSO comparison."""
    runs_dir = Path(runs_dir)
    rows = read_rows(runs_dir)
    if rows.empty:
        return f"(no scenario study in {runs_dir})\n"
    done = rows.groupby("state")["scenario"].nunique()
    lines = [
        "| part | converged | seed | converged within 100 m | dry touchdowns | flights "
        "(mean) | s / state (mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    for part, g in rows.groupby("part", sort=False):
        ran = g[g["outcome"] != "not run"]
        ok = ran[ran["converged"].astype(bool)]
        within = int((ok["miss_m"] <= MISS_GOAL_M).sum())
        if "propellant_left_n" in ran:  # dry: the engine cut before the touchdown
            dry = int((ran["propellant_left_n"] <= 1e-6).sum())
        else:
            dry = int((ran["propellant_used_n"] >= PROPELLANT_N - 1e-6).sum())
        lines.append(
            f"| {part} | {_pct(len(ok), len(ran))} | {SEED.get(str(part), '-')} | "
            f"{_pct(within, len(ran))} | {dry} | {ran['flights'].mean():.0f} | "
            f"{ran['wall_s'].mean():.1f} |"
        )
        if part == "hover2":
            ratio = hover2_reach(rows).reindex(ran["state"].to_numpy())
            reachable = ran[(ratio <= 1.0).to_numpy()]
            conv = reachable[reachable["converged"].astype(bool)]
            lines.append(
                f"| hover2, reachable only | {_pct(len(conv), len(reachable))} | - | "
                f"{_pct(int((conv['miss_m'] <= MISS_GOAL_M).sum()), len(reachable))} | - | "
                f"{reachable['flights'].mean():.0f} | {reachable['wall_s'].mean():.1f} |"
            )
    notes = []
    summary_path = runs_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    manifest_path = runs_dir / "manifest.json"
    manifest = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    total = int(manifest.get("identity", {}).get("n", 0))
    states = int(done.size)
    notes.append(
        f"{states} of {total or '?'} sampled states with at least one scenario done (seed "
        f"{manifest.get('identity', {}).get('seed', '?')})"
        + (f"; wall time {summary['wall_s']:.0f} s" if "wall_s" in summary else "")
        + f"; summed search time {rows['wall_s'].sum():.0f} s."
    )
    if (rows["part"] == "hover2").any():
        notes.append(
            "hover2, reachable only: the states whose hover lies within the reach bound of its "
            "propellant (`dv^2 / (4 go)`, any thrust profile, drag left out; "
            "docs/guide/scenarios.md)."
        )
        offset = rows[rows["part"] == "hover1"].set_index("state")["miss_m"]
        part2 = rows[(rows["part"] == "hover2") & (rows["outcome"] != "not run")]
        ok = part2["converged"].astype(bool).to_numpy()
        far = offset.reindex(part2["state"].to_numpy()).to_numpy()
        if ok.any() and (~ok).any():
            notes.append(
                f"hover2 by the hover's distance to the target: converged from up to "
                f"{far[ok].max() / 1e3:.2f} km; the {int((~ok).sum())} not converged from "
                f"{far[~ok].min() / 1e3:.2f} km to {far[~ok].max() / 1e3:.2f} km (a move "
                f"holding the weight up all the way reaches {holding_km(rows):.2f} km, median "
                f"over the hovers)."
            )
    pso = list(summary.get("pso") or [])
    for beside in sorted(runs_dir.parent.glob(f"{runs_dir.name}-pso*/summary.json")):
        pso += json.loads(beside.read_text()).get("pso") or []  # scripts/scenarios.sh's
    if pso:
        return "\n".join(lines + [""] + notes + [""] + pso_lines(pso)) + "\n"
    return "\n".join(lines + [""] + notes) + "\n"


#: Costs this close (relative to the search's) agree.
AGREE = 0.01


def pso_lines(pso: list[dict]) -> list[str]:
    """Per part, the PSO comparison's summary: feasibility, the costs' agreement, flights."""
    lines = [
        "| part (PSO comparison) | states | search converged | PSO within the conditions | "
        "costs within 1 % | search lower | PSO lower | flights, median (search, PSO) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    frame = pd.DataFrame(pso)
    for part, g in frame.groupby("part", sort=False):
        conv, feas = g["search_converged"].astype(bool), g["pso_feasible"].astype(bool)
        both = g[conv & feas]
        if both["search_cost"].notna().all() and len(both):
            scale = both["search_cost"].abs().clip(lower=1.0)
            rel = (both["pso_cost"] - both["search_cost"]) / scale
            agree, lower, higher = (
                str(int((rel.abs() <= AGREE).sum())),
                str(int((rel > AGREE).sum())),
                str(int((rel < -AGREE).sum())),
            )
        else:  # a targeting: no cost to compare, agreement is meeting the conditions
            agree, lower, higher = "- (targeting)", "-", "-"
        lines.append(
            f"| {part} | {len(g)} | {int(conv.sum())} | {int(feas.sum())} | {agree} | "
            f"{lower} | {higher} | {g['search_flights'].median():.0f}, "
            f"{g['pso_flights'].median():.0f} |"
        )
    lines += [
        "",
        "The PSO comparison: the first states of a separate study per scenario "
        "(`runs/scenarios-pso-NAME`), each deck's problem solved again by `mplcli.pso` "
        "(40 particles, up to 150 epochs, the same variables, bounds and cost, the end "
        "conditions as a penalty beyond the margins the search keeps: half an equality's "
        "tolerance, a one-sided condition's bound); within the conditions: by their "
        "tolerances; costs agree when within 1 % of the search's.",
    ]
    return lines


if __name__ == "__main__":
    import sys

    print(scenarios_table(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/scenarios")), end="")
