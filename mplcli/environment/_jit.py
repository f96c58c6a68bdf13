"""The numba decorator for allocation-free numeric functions (environment and engine core).

``hot`` compiles with ``cache=True`` and without numba's reference counting
(``_nrt=False``): a function that takes arrays but never allocates one does not need it,
and the atomic increments and decrements it would otherwise emit around every call cost
more than the arithmetic (they also block inlining and hoisting). Division follows IEEE
rules (``error_model="numpy"``: 1/0 is inf, not an exception), so a broken trajectory ends
with status ``nan`` instead of stopping the batch. Functions that allocate arrays (the
flight loop) use :data:`loop_options` with ``njit``.

Numba's on-disk cache only notices changes to a function's own file, not to the functions
it calls in other files nor to these options. So at import this module hashes every kernel
source file (the environment package and the engine's numeric modules) and, when the hash
differs from the one stamped beside the caches, deletes the stale cache files.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from numba import njit

F = TypeVar("F", bound=Callable[..., Any])
_OPTIONS: dict[str, Any] = {"cache": True, "_nrt": False, "error_model": "numpy"}


#: Options for the allocating flight-loop functions.
loop_options: dict[str, Any] = {"cache": True, "error_model": "numpy"}


def hot(fn: F) -> F:
    """Compile ``fn`` with numba (cached, no reference counting); see the module docstring."""
    compiled: F = njit(**_OPTIONS)(fn)
    return compiled


#: Source files whose compiled code the engine's kernels contain.
KERNEL_SOURCES = (
    "environment/_jit.py", "environment/interp.py", "environment/atmosphere.py",
    "environment/gravity.py", "environment/winds.py", "engine/layout.py", "engine/frames.py",
    "engine/dynamics.py", "engine/stepping.py", "engine/integrator.py",
)  # fmt: skip


def _drop_stale_caches() -> None:
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for name in KERNEL_SOURCES:
        try:
            digest.update((root / name).read_bytes())
        except OSError:
            return
    stamp = digest.hexdigest()
    marker = root / "engine" / "__pycache__" / "kernel-sources.sha256"
    try:
        if marker.is_file() and marker.read_text().strip() == stamp:
            return
        for package in ("engine", "environment"):
            cache = root / package / "__pycache__"
            for pattern in ("*.nbi", "*.nbc"):
                for stale in cache.glob(pattern):
                    stale.unlink(missing_ok=True)
        marker.parent.mkdir(exist_ok=True)
        marker.write_text(stamp + "\n")
    except OSError:  # a read-only installation: its sources do not change
        return


_drop_stale_caches()
