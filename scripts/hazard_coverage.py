#!/usr/bin/env python3
"""How much of the landing ellipse is hazardous, for a ``mplcli closed-loop --terrain`` run.

    python scripts/hazard_coverage.py RUN_DIR [--guidance G] [--workers N]

The ellipse is the 99 % ellipse of guidance G's touchdowns (default: the run's guidance
without avoidance), as offsets from their targets. Each state's hazard map (its own patch
when the run has ``--terrain-per-state``, with the run's hazard settings) gives the share
of the nodes inside the ellipse that are hazards; the coverage is their mean over the
states. Writes RUN_DIR/coverage.json (and prints it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from mplcli.environment.geodesy import tangent_offsets
from mplcli.environment.terrain.hazard import (
    HazardSettings,
    LandingEllipse,
    ellipse_coverage,
    hazard_map,
)
from mplcli.environment.terrain.spec import load_terrain, parse_terrain
from mplcli.mission.hazards import state_terrain
from mplcli.mission.retarget import MAP_HALF_SIZE_M


def _state_coverage(job: tuple[str, dict, tuple[float, float], LandingEllipse]) -> float:
    text, settings, target, ellipse = job
    terrain = load_terrain(parse_terrain(text))
    hmap = hazard_map(terrain, HazardSettings(**settings), centre=target,
                      half_size_m=MAP_HALF_SIZE_M, spacing_m=2.0)  # fmt: skip
    return ellipse_coverage(hmap, target, ellipse)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run", type=Path)
    p.add_argument("--guidance", help="the guidance whose touchdowns make the ellipse")
    p.add_argument("--workers", type=int, default=2)
    a = p.parse_args(argv)
    ident = json.loads((a.run / "manifest.json").read_text(encoding="utf-8"))["identity"]
    if "terrain" not in ident:
        raise SystemExit(f"{a.run}: not a closed-loop run over a terrain (--terrain)")
    rows = pd.read_parquet(a.run / "results.parquet")
    names = sorted({str(g) for g in rows["guidance"] if not str(g).endswith("+avoid")})
    name = a.guidance or (names[0] if names else None)
    if name is None:
        raise SystemExit(f"{a.run}: no guidance without avoidance to make the ellipse")
    rows = rows[rows["guidance"] == name].sort_values(["state", "case"])
    north, east = [], []
    for r in rows.itertuples():
        n, e = tangent_offsets(r.touchdown_lat_deg, r.touchdown_lon_deg, r.target_lat_deg,
                               r.target_lon_deg, r.target_alt_m)  # fmt: skip
        north.append(float(n))
        east.append(float(e))
    ok = (rows["status"] == "ok").to_numpy()
    ellipse = LandingEllipse.of(np.array(north)[ok], np.array(east)[ok])
    states = rows.drop_duplicates("state")
    jobs = [(state_terrain(ident["terrain"], int(s)) if ident.get("terrain_per_state")
             else ident["terrain"], ident["hazards"], (float(la), float(lo)), ellipse)
            for s, la, lo in zip(states["state"], states["target_lat_deg"],
                                 states["target_lon_deg"], strict=True)]  # fmt: skip
    with ProcessPoolExecutor(max(1, a.workers)) as pool:
        shares = list(pool.map(_state_coverage, jobs, chunksize=8))
    finite = [s for s in shares if math.isfinite(s)]
    major, minor = ellipse.semi_axes_m()
    out = {
        "guidance": name, "states": len(jobs), "touchdowns": int(ok.sum()),
        "ellipse": {"probability": ellipse.probability, "mean_north_east_m": ellipse.mean,
                    "semi_major_m": major, "semi_minor_m": minor},
        "coverage_mean": float(np.mean(finite)) if finite else None,
        "coverage_per_state_quartiles": ([float(q) for q in np.quantile(finite, [0.25, 0.5, 0.75])]
                                         if finite else None),
        "hazards": ident["hazards"], "terrain": ident["terrain"],
        "terrain_per_state": bool(ident.get("terrain_per_state")),
    }  # fmt: skip
    (a.run / "coverage.json").write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    json.dump(out, sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
