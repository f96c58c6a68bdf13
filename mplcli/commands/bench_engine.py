"""``mplcli bench engine``: how fast the engine flies the MPL deck, alone and in batches."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import click
import numpy as np

from mplcli.commands._options import at_least, echo_json, json_option, seed_option
from mplcli.errors import MplcliError

if TYPE_CHECKING:  # pragma: no cover
    from mplcli.engine import FlightProgram

#: Random control ranges: (key, low, high). Keys the deck does not set are left out.
CONTROL_RANGES: tuple[tuple[str, float, float], ...] = (
    ("value@25", 0.0, 40.0),
    ("value@30", 0.0, 40.0),
    ("value@35", 0.0, 40.0),
    ("value@40", 0.0, 40.0),
    ("bnkpc(1)@30", -60.0, 60.0),
    ("bnkpc(1)@35", -60.0, 60.0),
    ("bnkpc(1)@40", -60.0, 60.0),
    ("bnkpc(2)@30", -2.0, 2.0),
    ("bnkpc(2)@35", -2.0, 2.0),
    ("bnkpc(2)@40", -2.0, 2.0),
    ("value@255", 0.0, 5.0),
    ("value@260", 0.0, 20.0),
    ("value@265", 0.0, 20.0),
    ("etapc(1)@255", 0.5, 1.0),
    ("etapc(1)@260", 0.5, 1.0),
    ("etapc(1)@265", 0.5, 1.0),
    ("alppc(1)@255", -120.0, -60.0),
    ("alppc(1)@260", -120.0, -60.0),
    ("alppc(1)@265", -120.0, -60.0),
    ("betpc(1)@255", -10.0, 10.0),
    ("betpc(1)@260", -10.0, 10.0),
    ("betpc(1)@265", -10.0, 10.0),
    ("bnkpc(1)@255", -180.0, 180.0),
    ("bnkpc(1)@260", -180.0, 180.0),
    ("bnkpc(1)@265", -180.0, 180.0),
)
#: Handoff-state dispersions around the deck's own state: (key, half-width, relative?).
STATE_SPREAD: tuple[tuple[str, float, bool], ...] = (
    ("gdalt", 3700.0, False),
    ("gdlat", 0.05, False),
    ("long", 0.1, False),
    ("velr", 0.05, True),
    ("azvelr", 2.0, False),
    ("gammar", 2.0, False),
)


def default_deck() -> Path:
    """The MPL deck: bundled in ``mplcli/data/decks`` if present, else the repository's."""
    bundled = resources.files("mplcli") / "data" / "decks" / "mpl.inp"
    if bundled.is_file():
        return Path(str(bundled))
    repo = Path(__file__).resolve().parents[2] / "decks" / "mpl.inp"
    if repo.is_file():
        return repo
    raise MplcliError("the MPL deck is not bundled with this installation: pass --deck PATH")


def random_params(
    program: FlightProgram, n_states: int, n_particles: int, seed: int
) -> dict[str, np.ndarray]:
    """Per-trajectory values: ``n_states`` dispersed handoff states x ``n_particles`` controls."""
    rng = np.random.default_rng(seed)
    n = n_states * n_particles
    params: dict[str, np.ndarray] = {}
    for key, half, relative in STATE_SPREAD:
        base = program.value(key)
        width = half * abs(base) if relative else half
        params[key] = np.repeat(base + rng.uniform(-width, width, n_states), n_particles)
    for key, low, high in CONTROL_RANGES:
        try:
            program.column_of(key)
        except MplcliError:
            continue
        params[key] = rng.uniform(low, high, n)
    return params


@click.command("engine")
@click.option("--deck", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Deck to fly (default: the MPL deck).")  # fmt: skip
@click.option("--states", default=76, show_default=True, help="Dispersed handoff states.")
@click.option("--particles", default=24, show_default=True, help="Control sets per state.")
@click.option("--single", default=48, show_default=True,
              help="Trajectories flown one at a time (parse overrides, compile, fly).")  # fmt: skip
@seed_option("Seed of the random controls.")
@click.option("--threads", default=2, show_default=True,
              help="Threads of the multi-threaded batch (compared with one).")  # fmt: skip
@click.option("--repeat", default=3, show_default=True,
              help="Timed runs of each batch and of the floor kernel (best kept).")  # fmt: skip
@json_option("Print the figures as JSON on stdout instead of the text.")
def bench_engine(deck: Path | None, states: int, particles: int, single: int, seed: int,
                 threads: int, repeat: int, as_json: bool) -> None:  # fmt: skip
    """Fly the MPL deck once, then states x particles random trajectories in one batch.

    Prints the wall time per trajectory, the cost per trajectory-step per core (the
    process's CPU time over the RK4 steps flown: robust on a shared machine; the wall time
    beside it), the same for the floor kernel (:mod:`mplcli.bench.engine_floor`, a minimal
    RK4 point mass measured in the same run) and the ratio of the two, the batch's wall
    time on one thread and on ``--threads``, and the speed-up of batch mode over flying the
    same trajectories one at a time (each one re-applying its values to the parsed deck,
    compiling and flying it). Each batch is timed ``--repeat`` times, the best kept.
    """
    from mplcli.bench.engine_floor import measure_floor
    from mplcli.deck import load_deck, with_overrides
    from mplcli.engine import compile_deck, fly, fly_batch, format_key, parse_key
    from mplcli.pipeline.progress import compile_notice

    for name, value, low in (("--states", states, 1), ("--particles", particles, 1),
                             ("--single", single, 0), ("--threads", threads, 1),
                             ("--repeat", repeat, 1)):  # fmt: skip
        at_least(name, value, low)
    say = _Say(as_json)
    path = deck or default_deck()
    parsed = load_deck(str(path))
    program = compile_deck(parsed)
    compile_notice(not as_json)
    t0 = time.perf_counter()
    first = fly(program)
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    reps = 5
    for _ in range(reps):
        one = fly(program)
    t_one = (time.perf_counter() - t0) / reps
    say(f"deck: {path}")
    say(f"single flight: {one.status}, {one.steps} RK4 steps, {t_one * 1e3:.2f} ms "
               f"({t_one / one.steps * 1e6:.3f} us per step; first call {warm:.2f} s "
               f"incl. loading the compiled kernel)")  # fmt: skip
    del first
    fig: dict[str, object] = {
        "deck": str(path),
        "single": {"status": one.status, "steps": one.steps, "seconds": t_one,
                   "us_per_step": t_one / one.steps * 1e6, "first_call_s": warm},
    }  # fmt: skip

    n = states * particles
    params = random_params(program, states, particles, seed)
    t_batch = c_batch = t_multi = float("inf")
    batch = multi = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        c0 = time.process_time()
        batch = fly_batch(program, params, threads=1)
        c_batch = min(c_batch, time.process_time() - c0)
        t_batch = min(t_batch, time.perf_counter() - t0)
        if threads > 1:
            t0 = time.perf_counter()
            multi = fly_batch(program, params, threads=threads)
            t_multi = min(t_multi, time.perf_counter() - t0)
    assert batch is not None
    if multi is not None and not np.array_equal(multi.final, batch.final, equal_nan=True):
        raise MplcliError(f"the batch on {threads} threads differs from the batch on one")
    floor = measure_floor(repeats=repeat)
    steps = int(batch.steps.sum())
    names, counts = np.unique(batch.status_names, return_counts=True)
    say(f"batch: {n} trajectories ({states} states x {particles} particles, seed {seed}), "
               f"{steps} RK4 steps, status " +
               ", ".join(f"{k} {c}" for k, c in zip(names, counts, strict=True)))  # fmt: skip
    say(f"batch wall time: {t_batch:.3f} s = {t_batch / n * 1e3:.3f} ms per trajectory "
               f"({steps / n:.0f} steps each)")  # fmt: skip
    per_step = c_batch / steps
    say(f"cost per trajectory-step per core: {per_step * 1e6:.3f} us CPU time "
               f"({t_batch / steps * 1e6:.3f} us wall; one thread; target <= 0.3 us)")  # fmt: skip
    say(f"floor kernel (minimal RK4 point mass, exponential atmosphere): "
               f"{floor * 1e9:.0f} ns per step; mplcli {per_step * 1e9:.0f} ns per step = "
               f"{per_step / floor:.1f}x the floor (target <= 3x)")  # fmt: skip
    if threads > 1:
        say(f"threads: 1 thread {t_batch:.3f} s wall, {threads} threads {t_multi:.3f} s "
                   f"wall: speed-up {t_batch / t_multi:.2f}x (the same numbers)")  # fmt: skip
    say(f"load average: {_load()} (best of {repeat} runs each)")
    fig["batch"] = {
        "trajectories": n, "states": states, "particles": particles, "seed": seed,
        "steps": steps, "status": {str(k): int(c) for k, c in zip(names, counts, strict=True)},
        "wall_s": t_batch, "ms_per_trajectory": t_batch / n * 1e3,
        "cpu_us_per_step": per_step * 1e6, "wall_us_per_step": t_batch / steps * 1e6,
        "floor_ns_per_step": floor * 1e9, "floor_ratio": per_step / floor,
        "threads": threads, "threads_wall_s": t_multi if threads > 1 else None,
        "threads_speedup": t_batch / t_multi if threads > 1 else None,
    }  # fmt: skip
    fig["load_average"] = _load()
    fig["repeat"] = repeat
    fig["integrators"] = _accuracy(program, params, min(n, 48), say)

    k = min(single, n)
    keys = list(params)
    t0 = time.perf_counter()
    for i in range(k):
        texts = [f"{format_key(parse_key(key, program.events[0].number))}={float(params[key][i])!r}"
                 for key in keys]  # fmt: skip
        fly(compile_deck(with_overrides(parsed, texts)))
    t_single = (time.perf_counter() - t0) / max(k, 1)
    say(f"one at a time: {k} trajectories, {t_single * 1e3:.3f} ms per trajectory "
               "(overrides on the parsed deck + compile + fly)")  # fmt: skip
    say(f"speed-up of batch over one at a time: {t_single / (t_batch / n):.1f}x")
    fig["one_at_a_time"] = {"trajectories": k, "ms_per_trajectory": t_single * 1e3,
                            "batch_speedup": t_single / (t_batch / n)}  # fmt: skip
    if as_json:
        echo_json(fig)


class _Say:
    """``click.echo`` of the text figures, or nothing with ``--json``."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet

    def __call__(self, text: str = "") -> None:
        if not self.quiet:
            click.echo(text)


def _end_state_errors(final: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Per trajectory, the larger relative error of the final inertial position and
    velocity vectors."""
    from mplcli.engine import layout as L

    worst = np.zeros(len(final))
    for lo in (L.O_XI, L.O_VXI):
        d = np.linalg.norm(final[:, lo : lo + 3] - ref[:, lo : lo + 3], axis=1)
        worst = np.maximum(worst, d / np.linalg.norm(ref[:, lo : lo + 3], axis=1))
    return worst


#: Two references that differ by more than this (relative end state) mark a trajectory
#: whose end state the integration cannot pin down (an ill-conditioned flight).
CONDITIONED = 1e-9
#: The integrators compared: npc(2) code and label.
METHODS = (
    (1, "RK4 at the deck's dt"),
    (2, "Dormand-Prince 5(4), rtol 1e-9"),
    (3, "Dormand-Prince 5(4), rtol 1e-8"),
    (4, "Dormand-Prince 5(4), rtol 1e-7"),
    (5, "Dormand-Prince 5(4), rtol 1e-6"),
)


def _min_horizontal_airspeed(batch: object, i: int) -> float:
    """Smallest horizontal air-relative speed (m/s) recorded while the engine thrusts."""
    tr = batch.trajectory(i)  # type: ignore[attr-defined]
    c = tr.columns
    on = c["thrust"] > 0.0
    if not on.any():
        return float("nan")
    return float(np.hypot(c["ur"] - c["uw"], c["vr"] - c["vw"])[on].min())


def _accuracy(program: FlightProgram, params: dict[str, np.ndarray], k: int,
              say: Callable[[str], None]) -> dict[str, object]:  # fmt: skip
    """Steps, derivative evaluations and end-state errors of the fixed and adaptive steps
    on the first ``k`` trajectories, against Dormand-Prince 5(4) at 1e-13 with steps of at
    least a tenth of the deck's ``dt``.

    A second reference (1e-12, a twentieth of ``dt``) tells which trajectories the
    integration can pin down: where the two differ by more than :data:`CONDITIONED`, the
    end state is ill-conditioned (with the MPL deck's thrust pointed relative to the wind
    axes, a powered descent whose air-relative velocity passes through the vertical
    swings the thrust's azimuth with the last digits of the horizontal airspeed), and no
    integrator's figure there measures its error. The errors are reported over the
    well-conditioned trajectories (median and worst) and over all of them (worst).
    """
    from mplcli.engine import run_kernel, values_matrix, with_integrator

    values = values_matrix(program, {key: v[:k] for key, v in params.items()}, k)

    def finer(div: float) -> np.ndarray:
        out = values.copy()
        for col, key in enumerate(program.keys):
            if key[1] == "dt":
                out[:, col] /= div
        return out

    ref = run_kernel(with_integrator(program, 2, 1e-13), finer(10.0), record=True)
    ref2 = run_kernel(with_integrator(program, 2, 1e-12), finer(20.0), record=False)
    spread = _end_state_errors(ref2.final, ref.final)
    good = spread <= CONDITIONED
    bad = np.flatnonzero(~good)
    say(f"reference: Dormand-Prince 1e-13 (dt / 10); a second one (1e-12, dt / 20) agrees "
        f"within {CONDITIONED:.0e} on {int(good.sum())} of {k} trajectories")  # fmt: skip
    ill = []
    for i in bad[np.argsort(spread[bad])[::-1]]:
        vh = _min_horizontal_airspeed(ref, int(i))
        ill.append({"trajectory": int(i), "reference_spread": float(spread[i]),
                    "min_horizontal_airspeed_thrusting": vh})  # fmt: skip
    if ill:
        say("  ill-conditioned (the references differ): " + ", ".join(
            f"#{r['trajectory']} {r['reference_spread']:.1e} (horizontal airspeed "
            f"{r['min_horizontal_airspeed_thrusting']:.3f} m/s while thrusting)"
            for r in ill[:6]) + (" ..." if len(ill) > 6 else ""))  # fmt: skip
        say("  cause: the thrust is pointed relative to the wind axes; where a powered "
            "descent's air-relative velocity passes through the vertical its azimuth, and "
            "the thrust's, turn with the last digits of the horizontal airspeed")  # fmt: skip
    stages = {1: 4}
    base_evals = 0.0
    rows: list[dict[str, object]] = []
    for code, label in METHODS:
        c0 = time.process_time()
        got = run_kernel(with_integrator(program, code), values, record=False)
        cpu = time.process_time() - c0
        evals = stages.get(code, 6) * float(got.misc[:, 2].sum()) / k
        base_evals = base_evals or evals
        err = _end_state_errors(got.final, ref.final)
        med = float(np.median(err[good])) if good.any() else float("nan")
        worst_good = float(err[good].max()) if good.any() else float("nan")
        say(f"npc(2) = {code} ({label}): {got.steps.mean():.0f} steps and {evals:.0f} "
            f"derivative evaluations per trajectory ({base_evals / evals:.1f}x fewer), "
            f"{cpu / k * 1e3:.2f} ms CPU each; end-state error median {med:.1e}, worst "
            f"{worst_good:.1e} (well-conditioned), worst of all {float(err.max()):.1e} "
            f"(#{int(np.argmax(err))})")  # fmt: skip
        rows.append({"npc2": code, "integrator": label, "steps": float(got.steps.mean()),
                     "derivative_evaluations": evals, "fewer": base_evals / evals,
                     "cpu_ms": cpu / k * 1e3, "trajectories": k,
                     "end_state_error_median": med, "end_state_error_worst": worst_good,
                     "end_state_error_worst_all": float(err.max()),
                     "worst_trajectory": int(np.argmax(err))})  # fmt: skip
    return {
        "trajectories": k,
        "well_conditioned": int(good.sum()),
        "conditioned_within": CONDITIONED,
        "ill_conditioned": ill,
        "methods": rows,
    }


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "unknown"
