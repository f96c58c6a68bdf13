"""Figures of the topography sensor along flown trajectories (``mplcli terrain``), after
the seed's Figure 21: the terrain's deviation from its mean surface along each ground
track, the altimeter's measured against the true height above the ground, and a map of the
terrain with the tracks. Each function takes :func:`mplcli.mission.altimetry.record_sensor`'s
table and returns PNG bytes; :func:`hazard_png` draws a hazard map, its safe set and a
reachable footprint."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from numpy.typing import NDArray  # noqa: E402

from mplcli.environment.geodesy import tangent_offsets, tangent_point  # noqa: E402
from mplcli.environment.terrain.grid import Terrain  # noqa: E402
from mplcli.environment.terrain.hazard import HazardMap  # noqa: E402
from mplcli.environment.terrain.sensor import ground_heights  # noqa: E402
from mplcli.plots import png_bytes  # noqa: E402

#: At most this many trajectories get their own row in the altimeter figure.
MAX_PANELS = 6


def _label(rows: pd.DataFrame) -> str:
    first = rows.iloc[0]
    parts = [f"{k} {first[k]}" for k in ("guidance", "state_id", "state", "case") if k in rows]
    return ", ".join(parts) or f"trajectory {int(first['trajectory'])}"


def _groups(table: pd.DataFrame) -> list[pd.DataFrame]:
    return [rows for _, rows in table.groupby("trajectory", sort=True)]


def deviation_png(table: pd.DataFrame, title: str = "") -> bytes:
    """The terrain's deviation from its mean surface below the vehicle, along each
    trajectory, against time and against the distance to go to the trajectory's end."""
    fig, (by_time, by_range) = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    for rows in _groups(table):
        label = _label(rows)
        by_time.plot(rows["time"], rows["deviation_m"], lw=1.2, label=label)
        by_range.plot(rows["distance_to_go_m"] / 1000.0, rows["deviation_m"], lw=1.2,
                      label=label)  # fmt: skip
    mean = table.attrs.get("mean_surface_m")
    for ax in (by_time, by_range):
        ax.axhline(0.0, color="grey", lw=0.8, ls="--")
        ax.grid(True, alpha=0.3)
    by_time.set_xlabel("time (s)")
    by_range.set_xlabel("distance to go to the trajectory's end (km)")
    by_range.invert_xaxis()
    by_time.set_ylabel("terrain deviation from the mean surface (m)")
    by_time.legend(loc="best", fontsize=8)
    where = f" ({mean:.1f} m above the spheroid)" if mean is not None else ""
    fig.suptitle(f"terrain below the vehicle: deviation from the mean surface{where}"
                 + (f"\n{title}" if title else ""))  # fmt: skip
    return png_bytes(fig)


def altimeter_png(table: pd.DataFrame, noise_fraction: float | None = None,
                  title: str = "") -> bytes:  # fmt: skip
    """Per trajectory (the first :data:`MAX_PANELS`): the true height above the ground
    and the measured range against time, dropouts marked; beside it the range error as a
    percentage of the true height, with the noise setting's one-sigma band."""
    groups = _groups(table)[:MAX_PANELS]
    fig, axes = plt.subplots(len(groups), 2, figsize=(12, 3.2 * len(groups)), squeeze=False)
    for (height_ax, error_ax), rows in zip(axes, groups, strict=True):
        t = rows["time"].to_numpy(float)
        hagl = rows["hagl_m"].to_numpy(float)
        measured = rows["measured_m"].to_numpy(float)
        status = rows["status"].to_numpy(str)
        height_ax.plot(t, hagl, color="k", lw=1.2, label="true height above ground")
        height_ax.plot(t, measured, ".", ms=2, color="tab:blue", label="measured range")
        drop = status == "dropout"
        if drop.any():
            height_ax.plot(t[drop], hagl[drop], "x", ms=4, color="tab:red",
                           label=f"dropout ({int(drop.sum())})")  # fmt: skip
        gated = np.isin(status, ("below_min_range", "above_max_range", "no_ground"))
        if gated.any():
            height_ax.plot(t[gated], hagl[gated], "|", ms=4, color="tab:grey",
                           label=f"no reading: gate or no ground ({int(gated.sum())})")  # fmt: skip
        height_ax.set_ylabel("height (m)")
        height_ax.set_title(_label(rows), fontsize=9)
        height_ax.grid(True, alpha=0.3)
        height_ax.legend(loc="upper right", fontsize=7)
        with np.errstate(invalid="ignore", divide="ignore"):
            error = (measured - hagl) / hagl * 100.0
        error_ax.plot(t, error, ".", ms=2, color="tab:blue")
        if noise_fraction:
            for sign in (-1.0, 1.0):
                error_ax.axhline(sign * noise_fraction * 100.0, color="grey", lw=0.8, ls="--")
        error_ax.axhline(0.0, color="k", lw=0.6)
        error_ax.set_ylabel("measured - true (% of true)")
        error_ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("radar altimeter: measured range and true height above the ground"
                 + (f"\n{title}" if title else ""))  # fmt: skip
    fig.tight_layout()
    return png_bytes(fig)


def map_png(table: pd.DataFrame, terrain: Terrain, mean_m: float | None = None,
            title: str = "", nodes: int = 240) -> bytes:  # fmt: skip
    """The terrain's deviation from the mean surface (``mean_m``; the table's) over a box
    around the ground tracks, with the tracks and their ends, in km north and east of the
    first trajectory's end."""
    lat = table["gdlat"].to_numpy(float)
    lon = table["long"].to_numpy(float)
    first = _groups(table)[0]
    lat0, lon0 = float(first["gdlat"].iloc[-1]), float(first["long"].iloc[-1])
    north, east = tangent_offsets(lat, lon, lat0, lon0)
    span = max(float(np.ptp(north)), float(np.ptp(east)), 2000.0)
    margin = 0.1 * span
    n_axis = np.linspace(north.min() - margin, north.max() + margin, nodes)
    e_axis = np.linspace(east.min() - margin, east.max() + margin, nodes)
    grid_lat, grid_lon = tangent_point(n_axis[:, None], e_axis[None, :], lat0, lon0)
    heights = ground_heights(terrain, grid_lat, grid_lon)
    mean = table.attrs.get("mean_surface_m", 0.0) if mean_m is None else mean_m
    fig, ax = plt.subplots(figsize=(8, 7))
    image = ax.imshow(heights - mean, origin="lower", cmap="terrain", aspect="equal",
                      extent=(e_axis[0] / 1e3, e_axis[-1] / 1e3, n_axis[0] / 1e3,
                              n_axis[-1] / 1e3))  # fmt: skip
    fig.colorbar(image, ax=ax, shrink=0.8, label="deviation from the mean surface (m)")
    for rows in _groups(table):
        n, e = tangent_offsets(rows["gdlat"].to_numpy(float), rows["long"].to_numpy(float),
                               lat0, lon0)  # fmt: skip
        (line,) = ax.plot(e / 1e3, n / 1e3, lw=1.5, label=_label(rows))
        ax.plot(e[-1] / 1e3, n[-1] / 1e3, "o", ms=5, color=line.get_color())
        ax.plot(e[0] / 1e3, n[0] / 1e3, "^", ms=5, color=line.get_color())
    ax.set_xlabel("east (km)")
    ax.set_ylabel("north (km)")
    ax.legend(loc="best", fontsize=8, title="start ^, end o", title_fontsize=8)
    ax.set_title(f"terrain and ground tracks (origin {lat0:.4f} N, {lon0:.4f} E)"
                 + (f"\n{title}" if title else ""))  # fmt: skip
    return png_bytes(fig)


def hazard_png(hmap: HazardMap, reachable: NDArray[np.bool_], kite: NDArray[np.float64] | None,
               track: tuple[NDArray[np.float64], NDArray[np.float64]] | None,
               target: tuple[float, float], chosen: tuple[float, float] | None,
               title: str = "") -> bytes:  # fmt: skip
    """The hazard map (:class:`~mplcli.environment.terrain.hazard.HazardMap`) in m from its
    centre: hazards, the margin around them, the safe set, the reachable footprint
    (``reachable``: a mask on the map's nodes; ``kite``: its kite's corners, north/east),
    a ground track, the target and the chosen safe spot."""
    from matplotlib.colors import ListedColormap

    classes = np.where(hmap.unsafe, 0, np.where(hmap.safe, 2, 1))
    cmap = ListedColormap(["#c0392b", "#f5b041", "#d5f5e3"])
    extent = (float(hmap.east_m[0]), float(hmap.east_m[-1]), float(hmap.north_m[0]),
              float(hmap.north_m[-1]))  # fmt: skip
    fig, ax = plt.subplots(figsize=(8, 7.5))
    ax.imshow(classes, origin="lower", cmap=cmap, vmin=0, vmax=2, extent=extent,
              interpolation="nearest", aspect="equal")  # fmt: skip
    if reachable.any():
        ax.contour(hmap.east_m, hmap.north_m, reachable.astype(float), levels=[0.5],
                   colors="#1f618d", linewidths=1.5)  # fmt: skip
    if kite is not None and len(kite):
        closed = np.vstack([kite, kite[:1]])
        ax.plot(closed[:, 1], closed[:, 0], "--", color="#1f618d", lw=1.0)
    if track is not None:
        ax.plot(track[1], track[0], color="k", lw=1.0)
    ax.plot(target[1], target[0], "x", color="k", ms=9, mew=2)
    if chosen is not None:
        ax.plot(chosen[1], chosen[0], "o", mfc="none", mec="#117a65", ms=11, mew=2)
    ax.set_xlim(extent[0], extent[1])
    ax.set_ylim(extent[2], extent[3])
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color="#c0392b", label=f"hazard ({100 * hmap.unsafe.mean():.1f} %)"),
               Patch(color="#f5b041", label=f"within {hmap.settings.margin_m:g} m of one"),
               Patch(color="#d5f5e3", label=f"safe ({100 * hmap.safe.mean():.1f} %)"),
               Line2D([], [], color="#1f618d", label="reachable footprint"),
               Line2D([], [], color="#1f618d", ls="--", label="its kite"),
               Line2D([], [], color="k", marker="x", ls="", label="target"),
               Line2D([], [], color="#117a65", marker="o", mfc="none", ls="",
                      label="nearest safe, reachable")]  # fmt: skip
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    s = hmap.settings
    ax.set_title(f"hazards: slope > {s.slope_limit_deg:g} deg or roughness > "
                 f"{s.roughness_limit_m:g} m over {s.footprint_m:g} m"
                 + (f"\n{title}" if title else ""), fontsize=10)  # fmt: skip
    return png_bytes(fig)
