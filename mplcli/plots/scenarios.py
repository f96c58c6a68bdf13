"""Figures of the scenario study (like the seed's Figures 8-16): handoff and landed points
per scenario part, and propellant used per state. Each returns PNG bytes."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from mplcli.environment.geodesy import tangent_offsets  # noqa: E402
from mplcli.mission.scenarios import LATREFGD, LONREF, SURFACE_M  # noqa: E402
from mplcli.plots import png_bytes  # noqa: E402


def ellipse_png(rows: pd.DataFrame, part: str) -> bytes:
    """Handoff points (circles) and landed points of the converged states (crosses), km
    east and north of the target."""
    hn, he = tangent_offsets(
        rows["initial_gdlat"].to_numpy(),
        rows["initial_long"].to_numpy(),
        LATREFGD,
        LONREF,
        SURFACE_M,
    )
    ok = rows[rows["converged"].astype(bool)]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.plot(he / 1e3, hn / 1e3, "o", mfc="none", color="tab:blue", label="handoff")
    ax.plot(
        ok["east_m"] / 1e3,
        ok["north_m"] / 1e3,
        "x",
        color="tab:green",
        label=f"{part}: converged ({len(ok)} of {len(rows)})",
    )
    ax.plot([0], [0], "r*", ms=12, label="target")
    ax.set_xlabel("east of the target [km]")
    ax.set_ylabel("north of the target [km]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Scenario study, {part}: handoff points and touchdowns of {len(rows)} states")
    return png_bytes(fig)


def propellant_png(rows: pd.DataFrame, part: str) -> bytes:
    """Propellant used per state (N), converged states filled, the others hollow."""
    fig, ax = plt.subplots(figsize=(6.5, 3.5))
    ok = rows["converged"].astype(bool)
    ax.plot(
        rows["state"][ok], rows["propellant_used_n"][ok], ".", color="tab:orange", label="converged"
    )
    ax.plot(
        rows["state"][~ok],
        rows["propellant_used_n"][~ok],
        "o",
        mfc="none",
        color="grey",
        label="not converged",
    )
    ax.set_xlabel("state")
    ax.set_ylabel("propellant used [N]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Scenario study, {part}: propellant used per state")
    return png_bytes(fig)


def study_pngs(table: pd.DataFrame) -> dict[str, bytes]:
    """Every figure, by file name."""
    out = {}
    for part, rows in table.groupby("part", sort=False):
        rows = rows[rows["outcome"] != "not run"]
        if rows.empty:
            continue
        out[f"{part}_ellipse.png"] = ellipse_png(rows, str(part))
        out[f"{part}_propellant.png"] = propellant_png(rows, str(part))
    return out
