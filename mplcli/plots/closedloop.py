"""Figures of a closed-loop Monte Carlo (``mplcli closed-loop``), each guidance beside the
others on the same cases: the miss and touchdown-speed CDFs, the propellant used, and the
ground tracks of the worst cases. Each function returns PNG bytes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from mplcli.plots import png_bytes  # noqa: E402

#: Reference lines on the miss CDF (m) and the speed CDF (m/s).
MISS_MARKS_M = (10.0, 100.0)
SPEED_MARK_MPS = 1.0


def _cdf(ax: plt.Axes, values: ArrayLike, label: str) -> None:
    v = np.sort(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return
    p = np.arange(1, v.size + 1) / v.size * 100.0
    ax.step(v, p, where="post", label=f"{label} ({v.size} cases)")


def cdf_png(groups: Mapping[str, ArrayLike], what: str, unit: str, marks: Sequence[float],
            log: bool = True, title: str = "") -> bytes:  # fmt: skip
    """The CDF (percent of cases at or below) of ``what`` per group (guidance)."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, values in groups.items():
        _cdf(ax, values, label)
    for m in marks:
        ax.axvline(m, color="grey", lw=0.8, ls="--")
    if log:
        ax.set_xscale("log")
    ax.set_xlabel(f"{what} ({unit})")
    ax.set_ylabel("cases at or below (%)")
    ax.set_ylim(0, 100)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"{what}: cumulative distribution" + (f"\n{title}" if title else ""))
    return png_bytes(fig)


def miss_cdf_png(groups: Mapping[str, ArrayLike], title: str = "") -> bytes:
    """Miss distance CDF (log scale) with the 10 m and 100 m marks."""
    clipped = {k: np.maximum(np.asarray(v, dtype=float), 1e-2) for k, v in groups.items()}
    return cdf_png(clipped, "miss distance", "m", MISS_MARKS_M, True, title)


def speed_cdf_png(groups: Mapping[str, ArrayLike], title: str = "") -> bytes:
    """Touchdown speed CDF with the 1 m/s mark."""
    clipped = {k: np.maximum(np.asarray(v, dtype=float), 1e-3) for k, v in groups.items()}
    return cdf_png(clipped, "touchdown speed", "m/s", (SPEED_MARK_MPS,), True, title)


def propellant_png(groups: Mapping[str, ArrayLike], carried_n: float | None = None,
                   title: str = "") -> bytes:  # fmt: skip
    """Propellant used per case (N), one histogram per group, with what the vehicle
    carries when given."""
    fig, ax = plt.subplots(figsize=(7, 4.5))
    data = {k: np.asarray(v, dtype=float) for k, v in groups.items()}
    finite = np.concatenate([v[np.isfinite(v)] for v in data.values()] or [np.zeros(0)])
    top = max(float(finite.max()) if finite.size else 1.0, carried_n or 0.0, 1.0)
    bins = [float(b) for b in np.linspace(0.0, top * 1.02, 40)]
    for label, v in data.items():
        ax.hist(v[np.isfinite(v)], bins=bins, histtype="step", lw=1.5, label=label)
    if carried_n:
        ax.axvline(carried_n, color="red", lw=1, ls="--", label=f"carried {carried_n:.0f} N")
    ax.set_xlabel("propellant used (N, Mars weight)")
    ax.set_ylabel("cases")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title("propellant used" + (f"\n{title}" if title else ""))
    return png_bytes(fig)


def ground_tracks_png(tracks: Mapping[str, Sequence[tuple[str, ArrayLike, ArrayLike]]],
                      title: str = "") -> bytes:  # fmt: skip
    """Ground tracks (km east and north of the target) of the worst cases: one panel per
    group, ``(label, north_m, east_m)`` per track; the touchdown marked with a cross."""
    n = max(1, len(tracks))
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 5), squeeze=False)
    for ax, (group, lines) in zip(axes[0], tracks.items(), strict=False):
        for label, north, east in lines:
            nn, ee = np.asarray(north) / 1000.0, np.asarray(east) / 1000.0
            (line,) = ax.plot(ee, nn, lw=1.2, label=label)
            if nn.size:
                ax.plot(ee[-1], nn[-1], "x", color=line.get_color(), ms=8)
        ax.plot(0.0, 0.0, "k*", ms=12, label="target")
        ax.set_xlabel("east of target (km)")
        ax.set_ylabel("north of target (km)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(f"{group}: worst cases")
    if title:
        fig.suptitle(title)
    return png_bytes(fig)
