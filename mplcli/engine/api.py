"""Fly decks: :func:`fly` for one trajectory, :func:`fly_batch` for many.

Batch mode takes ONE compiled program plus per-trajectory values, so the optimizer never
re-parses text::

    program = compile_deck(load_deck("decks/mpl.inp"))
    result = fly_batch(program, {(30.0, "bnkpc", 1): banks, "value@25": fire_times})

Keys are ``(event_number, name, index)`` tuples or their text form (``bnkpc(1)@30``,
``value@25``, ``gdalt`` for the first event); each maps to a scalar or an array of shape
``(n,)``. A list of decks that share one event structure can be flown too
(:func:`fly_batch` with a sequence of :class:`~mplcli.deck.Deck`). Every trajectory is
flown by the same compiled kernel whether alone or in a batch, so the numbers agree.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from mplcli import _jit
from mplcli.deck.model import Deck
from mplcli.engine import clock, dynamics, frames, ground, guidance, integrator, stepping
from mplcli.engine import layout as L
from mplcli.engine.integrator import MISC_NAMES, NMISC, fly_many
from mplcli.engine.program import KERNEL_ARRAYS, FlightProgram, compile_deck, format_key
from mplcli.engine.result import BatchResult, Trajectory
from mplcli.environment import atmosphere, geodesy, gravity, interp, winds
from mplcli.errors import MplcliError

#: Per-trajectory values: ``{key: scalar or array (n,)}``; keys are ``(event, name, index)``
#: tuples or their text form (see :func:`mplcli.engine.program.parse_key`).
Params = Mapping[Any, ArrayLike]


def values_matrix(program: FlightProgram, params: Params | None = None,
                  n: int | None = None) -> np.ndarray:  # fmt: skip
    """The ``(n, m)`` values matrix: the program's baseline with ``params`` applied.

    ``n`` defaults to the length of the array-valued parameters (1 if all are scalars).
    """
    params = dict(params or {})
    columns: list[tuple[int, np.ndarray]] = []
    sizes = set()
    for key, val in params.items():
        arr = np.asarray(val, dtype=float)
        if arr.ndim > 1:
            raise MplcliError(f"parameter {key!r}: expected a scalar or an array of shape (n,)")
        if arr.ndim == 1:
            sizes.add(arr.shape[0])
        columns.append((program.column_of(key), arr))
    if len(sizes) > 1:
        raise MplcliError(f"batch parameters have different lengths: {sorted(sizes)}")
    count = n if n is not None else (sizes.pop() if sizes else 1)
    if sizes and count not in sizes:
        raise MplcliError(f"n = {count} does not match the parameter length {sizes.pop()}")
    values = np.tile(program.values, (count, 1))
    for col, arr in columns:
        values[:, col] = arr
    _check(program, values)
    return values


def _check(program: FlightProgram, values: np.ndarray) -> None:
    for col, key in enumerate(program.keys):
        if key[1] in ("dt", "guidhz"):
            bad = np.flatnonzero(~(values[:, col] > 0.0))
            if len(bad):
                raise MplcliError(
                    f"{format_key(key)} must be positive "
                    f"(trajectory {int(bad[0])} has {float(values[bad[0], col])!r})"
                )
        if key[1] in ("guidm", "navsd"):
            v = values[:, col]
            bad = np.flatnonzero(~((v == np.round(v)) & (v >= 0.0) & (v < 2.0**53)))
            if len(bad):
                raise MplcliError(
                    f"{format_key(key)} must be a non-negative integer "
                    f"(trajectory {int(bad[0])} has {float(values[bad[0], col])!r})"
                )


def stack_decks(decks: Sequence[Deck]) -> tuple[FlightProgram, np.ndarray]:
    """Compile decks sharing one event structure: ``(program of the first, values)``."""
    if not decks:
        raise MplcliError("no decks to fly")
    programs = [compile_deck(d) for d in decks]
    base = programs[0]
    for p in programs[1:]:
        if p.structure_digest != base.structure_digest:
            raise MplcliError(_difference(base, p))
    return base, np.stack([p.values for p in programs])


def _difference(a: FlightProgram, b: FlightProgram) -> str:
    head = f"{b.deck_path} does not share the event structure of {a.deck_path}: "
    ea = [(e.number, e.kind, e.criterion) for e in a.events]
    eb = [(e.number, e.kind, e.criterion) for e in b.events]
    if ea != eb:
        for x, y in zip(ea, eb, strict=False):
            if x != y:
                return head + f"event {x[0]:g} ({x[2]}) vs event {y[0]:g} ({y[2]})"
        return head + f"{len(ea)} events vs {len(eb)}"
    ka, kb = set(a.keys), set(b.keys)
    if ka != kb:
        only_a = sorted(ka - kb, key=str)
        only_b = sorted(kb - ka, key=str)
        parts = []
        if only_a:
            parts.append(f"only the first sets {', '.join(format_key(k) for k in only_a[:5])}")
        if only_b:
            parts.append(f"only {b.deck_path} sets {', '.join(format_key(k) for k in only_b[:5])}")
        return head + "; ".join(parts)
    for name in KERNEL_ARRAYS:
        if not np.array_equal(a.arrays[name], b.arrays[name]):
            what = {
                "hdr": "tables",
                "pool": "table breakpoints or values",
                "s0": "models (atmosphere, defaults)",
                "ev_reset": "steering re-sets",
            }
            return head + f"they differ in {what.get(name, name)}"
    return head + "the input order differs"


#: The modules whose compiled code the flight kernel contains: their numba caches go stale
#: together (see :func:`mplcli._jit.drop_stale_caches`).
KERNEL_MODULES = (
    integrator,
    stepping,
    guidance,
    clock,
    dynamics,
    ground,
    frames,
    L,
    interp,
    atmosphere,
    gravity,
    winds,
    geodesy,
)


@functools.cache
def _fresh_caches() -> None:
    """Drop stale kernel caches once per process, before the first kernel call."""
    _jit.drop_stale_caches(KERNEL_MODULES)


def kernel_compiled() -> bool | None:
    """Whether the flight kernel runs without compiling: already compiled in this process or
    in numba's on-disk cache (stale caches dropped first); None if that cannot be told.

    A cold cache costs a minute or more at the first flight
    (:func:`mplcli.pipeline.progress.compile_notice` says so).
    """
    _fresh_caches()
    return _jit.cache_holds(fly_many)


#: The environment variable giving the default number of threads of a batch.
THREADS_ENV = "MPLCLI_THREADS"


def default_threads() -> int:
    """Threads a batch uses when not told: ``$MPLCLI_THREADS``, else 1.

    One by default because the campaigns and the Monte Carlo already fly in worker
    processes (two on this machine): threads inside each would oversubscribe the cores.
    Set ``MPLCLI_THREADS=2`` (or pass ``threads``) in a single process with cores to spare.
    """
    text = os.environ.get(THREADS_ENV, "").strip()
    if not text:
        return 1
    try:
        count = int(text)
    except ValueError:
        raise MplcliError(f"{THREADS_ENV}={text!r}: expected a positive integer") from None
    if count < 1:
        raise MplcliError(f"{THREADS_ENV}={text!r}: expected a positive integer")
    return count


#: Chunks per thread: trajectories differ in length, so a thread that finishes early
#: takes the next chunk.
CHUNKS_PER_THREAD = 4


def _chunks(n: int, threads: int) -> list[tuple[int, int]]:
    count = min(n, threads * CHUNKS_PER_THREAD) if threads > 1 else 1
    edges = np.linspace(0, n, max(count, 1) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:], strict=True) if b > a]


def run_kernel(
    program: FlightProgram, values: np.ndarray, record: bool = True, threads: int | None = None
) -> BatchResult:
    """Fly every row of ``values`` (shape ``(n, len(program.keys))``) with ``program``.

    ``threads`` (default :func:`default_threads`) flies contiguous chunks of rows at once;
    each trajectory is flown by the same compiled code whatever the chunk, so the results
    are the same, bit for bit, for any number of threads.
    """
    values = np.ascontiguousarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(program.keys):
        raise MplcliError(f"values must have shape (n, {len(program.keys)}), not {values.shape}")
    n = values.shape[0]
    n_ev = len(program.events)
    ev_state = np.zeros((n, n_ev), np.int64)
    ev_time = np.zeros((n, n_ev))
    ev_row = np.zeros((n, n_ev), np.int64)
    final = np.zeros((n, L.NOUT))
    misc = np.zeros((n, NMISC))
    gm = np.zeros((n, guidance.NG))
    arrays = [program.arrays[k] for k in KERNEL_ARRAYS]
    _fresh_caches()
    kernel: Any = fly_many
    count = default_threads() if threads is None else int(threads)
    if count < 1:
        raise MplcliError(f"threads = {threads!r}: expected a positive integer")
    chunks = _chunks(n, count)

    def fly_chunk(lo_hi: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = lo_hi
        out: tuple[np.ndarray, np.ndarray] = kernel(
            *arrays, values[lo:hi], record, ev_state[lo:hi], ev_time[lo:hi], ev_row[lo:hi],
            final[lo:hi], misc[lo:hi], gm[lo:hi],
        )  # fmt: skip
        return out

    if len(chunks) <= 1:
        records, offsets = fly_chunk((0, n))
    else:
        with ThreadPoolExecutor(max_workers=min(count, len(chunks))) as pool:
            parts = list(pool.map(fly_chunk, chunks))
        records = np.concatenate([r for r, _ in parts]) if parts else np.empty((0, L.NOUT))
        offsets = np.zeros(n + 1, np.int64)
        for (lo, hi), (_, off) in zip(chunks, parts, strict=True):
            offsets[lo + 1 : hi + 1] = off[1:] + offsets[lo]
    guidance_seconds(misc)
    return BatchResult(
        program, values, records, offsets, final, ev_state, ev_time, ev_row, misc, gm
    )


_CYCLES = MISC_NAMES.index("guidance_cycles")
_SECONDS = MISC_NAMES.index("guidance_seconds")


def guidance_seconds(misc: np.ndarray) -> None:
    """Turn the kernel's cycle-counter ticks in ``misc`` column ``guidance_seconds`` into
    seconds, in place: 0 without guidance cycles, NaN where the counter reads 0 (see
    :mod:`.clock`; calibrated once per process, only when a trajectory was guided)."""
    guided = misc[:, _CYCLES] > 0.0
    if guided.any():
        misc[:, _SECONDS] = np.where(guided, misc[:, _SECONDS] * clock.seconds_per_tick(), 0.0)
    else:
        misc[:, _SECONDS] = 0.0


def fly_batch(
    source: FlightProgram | Deck | Sequence[Deck],
    params: Params | None = None,
    n: int | None = None,
    record: bool = True,
    threads: int | None = None,
) -> BatchResult:
    """Fly many trajectories that share one event structure.

    Parameters
    ----------
    source
        A compiled program, a deck, or a sequence of decks sharing one structure.
    params
        Per-trajectory values, ``{key: scalar or array (n,)}`` (only with a program or deck).
    n
        Number of trajectories (default: the parameters' length).
    record
        Keep the ``pinc`` rows; ``False`` keeps only the start, events, cut-off and stop.
    threads
        Threads to fly on (default :func:`default_threads`: ``$MPLCLI_THREADS`` or 1); the
        numbers do not depend on it.
    """
    if isinstance(source, Sequence) and not isinstance(source, (str, bytes)):
        if params:
            raise MplcliError("params apply to one program; pass decks or params, not both")
        program, values = stack_decks(list(source))
        _check(program, values)
    else:
        program = source if isinstance(source, FlightProgram) else compile_deck(source)
        values = values_matrix(program, params, n)
    return run_kernel(program, values, record, threads)


def fly(
    source: FlightProgram | Deck,
    overrides: Mapping[Any, float] | None = None,
    record: bool = True,
) -> Trajectory:
    """Fly one trajectory (the program's values with ``overrides`` applied)."""
    program = source if isinstance(source, FlightProgram) else compile_deck(source)
    values = values_matrix(program, dict(overrides or {}), 1)
    return run_kernel(program, values, record).trajectory(0)
