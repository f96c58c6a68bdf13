"""Plots: matplotlib (Agg backend), one module per figure family."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402


def png_bytes(fig: Figure) -> bytes:
    """``fig`` as PNG bytes (110 dpi, tight bounding box), the figure closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()
