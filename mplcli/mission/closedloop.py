"""Monte Carlo over handoff states x dispersed descents, open or closed loop: one row per
flown case, resumable and parallel (``mplcli closed-loop``).

Each handoff state comes with its open-loop deck (the MPL deck rendered with that state's
controls: the generator's or a campaign's, chosen by the command). A guidance law
(:mod:`mplcli.mission.guided`; ``open`` flies the deck's own controls) turns it into the
deck that is flown, and :func:`mplcli.mission.dispersed.fly_cases` flies it through
``cases_per_state`` dispersed descents.

Case ``j`` of state ``i`` is case :func:`case_index` ``(i, j) = i * CASE_STRIDE + j`` of the
descent dispersions with the run's seed, so a state's cases do not depend on how many
states or cases the run has, and any case can be re-flown alone:
``mplcli run DIR/guidance/G/decks/state_NNN.inp --set ...`` with the overrides
:meth:`~mplcli.mission.dispersed.DispersedDeck.overrides` gives for that index.

Directory (``-o runs/NAME``)::

    manifest.json                  what every guidance shares: states, cases, seed, controls
    decks/state_NNN.inp            each state's open-loop deck (its controls)
    guidance/G/manifest.json       guidance G's rate and parameters, progress
    guidance/G/decks/state_NNN.inp the deck flown under G (re-fly a case from it)
    guidance/G/parts/state_NNN/    finished states (rows, trajectories), renamed into place
    results.parquet                every guidance's rows, by guidance, state, case
    trajectories.parquet           the flown records, when asked for

A directory resumes only a run of the same states, cases, seed and controls (the root
manifest); another guidance adds a sibling under ``guidance/``, so the open loop and the
closed loop sit side by side on the same cases. The same guidance at another rate (or with
or without trajectories) is refused unless ``force``.

Over a terrain (a task's ``hazards``), each row also says whether the touchdown is on a
hazard, and a guidance that avoids hazards retargets its powered descent at the jettison
(:mod:`mplcli.mission.retarget`): its misses are then to the target it chose.

The maxima of dynamic pressure, bank and thrust tilt from the vertical are the engine's
own, measured on every accepted integration step (``BatchResult.extrema``), not only on
the recorded rows; the tilt is that of the thrust the dynamics apply, under either
steering (aerodynamic angles or Euler angles).
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from mplcli.deck import parse_text
from mplcli.deck.writer import write_deck
from mplcli.engine import BatchResult
from mplcli.engine import layout as L
from mplcli.engine.integrator import MISC_NAMES
from mplcli.environment.dispersed import DescentCase, DescentDispersions
from mplcli.errors import MplcliError
from mplcli.mission.dispersed import DispersedDeck, disperse
from mplcli.mission.retarget import (
    HAZARD_COLUMNS,
    HazardTask,
    aim_offsets,
    fly_over_terrain,
)
from mplcli.pipeline.executors import Executor
from mplcli.pipeline.io import write_bytes_atomic, write_parquet_atomic
from mplcli.pipeline.progress import progress_bar
from mplcli.pipeline.store import Parts, Refusals, Store, code_version, process_stamp

Array = NDArray[np.float64]

#: Case ``j`` of state ``i`` is descent case ``i * CASE_STRIDE + j``: at most this many
#: cases per state.
CASE_STRIDE = 1_000_000
#: Layout version of the directory (a resume across layouts is refused).
FORMAT = 1
KIND = "mplcli closed-loop"
#: The guidance that flies each deck's own (open-loop) controls.
OPEN = "open"
#: The percentages the report gives: within these misses (m), at most this speed (m/s).
MISS_LEVELS_M = (100.0, 10.0)
SPEED_LEVEL_MPS = 1.0
#: Columns of a results row, in order.
ROW_COLUMNS: tuple[str, ...] = (
    "guidance", "rate_hz", "state", "source_index", "case", "case_index", "status",
    "miss_m", "horizontal_miss_m", "altitude_miss_m",
    "touchdown_north_mps", "touchdown_east_mps", "touchdown_down_mps", "touchdown_speed_mps",
    "propellant_used_n", "propellant_left_n", "max_tilt_deg", "max_q_pa", "max_bank_deg",
    "guidance_cycles", "guidance_us_per_cycle", "flight_time_s",
    "nominal_miss_m", "nominal_touchdown_speed_mps",
)  # fmt: skip
#: Columns that measure the machine rather than the flight: left out where rows of two
#: runs are compared (a resume, 1 vs N workers, a case re-flown alone).
TIMING_COLUMNS: tuple[str, ...] = ("guidance_us_per_cycle",)
#: Columns of the trajectories table (besides ``guidance``, ``state``, ``case``).
TRAJECTORY_COLUMNS: tuple[str, ...] = (
    "time", "event", "gdalt", "gdlat", "long", "velr", "ur", "vr", "wr", "wprop", "thrust",
    "eta", "bnkang", "alpha", "q",
)  # fmt: skip
ROOT_REFUSALS = Refusals(
    changed="{root} holds a closed-loop run of other inputs ({keys}); use another -o, or "
    "--force to start over",
    foreign="{root} exists and is not a closed-loop run directory (no manifest.json)",
    unreadable="{path}: unreadable manifest ({exc}); use --force",
    kind="{root} holds something else than a closed-loop run; use another -o",
    options={"states_sha256": "STATES", "states_count": "STATES",
             "cases_per_state": "--cases-per-state", "seed": "--seed",
             "controls": "--controls", "controls_sha256": "--controls",
             "dispersions_sha256": "the descent dispersions (descent_dispersions.toml)",
             "terrain": "--terrain", "terrain_per_state": "--terrain-per-state",
             "hazards": "the hazard settings (--footprint, --slope-limit, "
                        "--roughness-limit, --hazard-margin)",
             "format": "the run format, changed by an mplcli update"},
)  # fmt: skip
GUIDANCE_REFUSALS = Refusals(
    changed="{root} holds this guidance flown with other options ({keys}); use another -o, "
    "or --force to fly it again",
    foreign=None,
    unreadable="{path}: unreadable manifest ({exc}); use --force",
    options={"rate_hz": "--rate", "params": "--firewire",
             "trajectories": "--trajectories", "guidance": "--guidance",
             "hazard_avoid": "--hazard-avoid"},
)  # fmt: skip


def case_index(state: int, case: int) -> int:
    """The descent-dispersion case of case ``case`` of state ``state``."""
    if not 0 <= case < CASE_STRIDE:
        raise MplcliError(f"case {case}: at most {CASE_STRIDE} cases per state")
    return int(state) * CASE_STRIDE + int(case)


def guidance_laws() -> dict[str, str]:
    """The guidance laws by name, with their descriptions (``open`` always)."""
    try:
        from mplcli.mission.guided import GUIDANCE
    except ImportError:
        return {OPEN: "the deck's own open-loop controls"}
    return {OPEN: "the deck's own open-loop controls", **dict(GUIDANCE)}


def guided_text(deck_text: str, label: str, guidance: str, rate_hz: float,
                params: Mapping[str, float] | None = None) -> str:  # fmt: skip
    """The deck text flown under ``guidance`` (``open``: ``deck_text`` itself)."""
    if guidance == OPEN:
        return deck_text
    from mplcli.mission.guided import guided_deck

    deck = guided_deck(parse_text(deck_text, label), guidance, rate_hz, **dict(params or {}))
    return write_deck(deck, [f"flown under guidance {guidance} at {rate_hz:g} Hz"])


@dataclass(frozen=True)
class StateTask:
    """One state's cases: its flown deck and which descent cases to fly."""

    state: int
    source_index: int
    deck_text: str
    label: str
    cases: tuple[int, ...]
    guidance: str
    rate_hz: float
    dispersions: DescentDispersions
    trajectories: bool = False
    hazards: HazardTask | None = None


@dataclass(frozen=True, eq=False)
class StateOutcome:
    """One state's rows (one per case) and, when asked for, its records."""

    state: int
    rows: pd.DataFrame
    trajectories: pd.DataFrame


def dispersed_state(task: StateTask) -> DispersedDeck:
    """The task's flown deck bound to its dispersions."""
    return disperse(parse_text(task.deck_text, task.label), task.dispersions)


def _misc(batch: BatchResult, name: str) -> Array:
    if name not in MISC_NAMES:
        return np.zeros(len(batch))
    return np.asarray(batch.misc[:, MISC_NAMES.index(name)], dtype=float)


def case_rows(batch: BatchResult, task: StateTask) -> pd.DataFrame:
    """One row per flown case of ``batch`` (row ``i`` is ``task.cases[i]``)."""
    off = batch.target_offsets()
    out = batch.final
    cycles = _misc(batch, "guidance_cycles")
    seconds = _misc(batch, "guidance_seconds")
    ext = batch.extrema
    bank = np.fmax(ext["max_bank_lifting_deg"], ext["max_bank_thrusting_deg"])
    rows = []
    for i, case in enumerate(task.cases):
        rec = batch.records[batch.offsets[i] : batch.offsets[i + 1]]
        col = {n: rec[:, k] for k, n in enumerate(L.OUTPUT_NAMES)}
        wprop = col["wprop"]
        drops = np.diff(wprop)
        rows.append({
            "guidance": task.guidance, "rate_hz": float(task.rate_hz), "state": task.state,
            "source_index": task.source_index, "case": i,
            "case_index": case, "status": L.STATUS_NAMES[int(batch.status[i])],
            "miss_m": float(off["distance"][i]),
            "horizontal_miss_m": float(off["horizontal"][i]),
            "altitude_miss_m": float(off["altitude"][i]),
            "touchdown_north_mps": float(out[i, L.OUTPUT_NAMES.index("ur")]),
            "touchdown_east_mps": float(out[i, L.OUTPUT_NAMES.index("vr")]),
            "touchdown_down_mps": float(out[i, L.OUTPUT_NAMES.index("wr")]),
            "touchdown_speed_mps": float(out[i, L.O_VELR]),
            "propellant_used_n": float(-drops[drops < 0].sum()) if drops.size else 0.0,
            "propellant_left_n": float(out[i, L.O_WPROP]),
            "max_tilt_deg": float(ext["max_tilt_thrusting_deg"][i]),
            "max_q_pa": float(ext["max_q_pa"][i]),
            "max_bank_deg": float(bank[i]),
            "guidance_cycles": int(cycles[i]),
            "guidance_us_per_cycle": (float(seconds[i] / cycles[i] * 1e6) if cycles[i] > 0
                                      else float("nan")),
            "flight_time_s": float(out[i, L.O_TIME]),
        })  # fmt: skip
    return pd.DataFrame(rows, columns=list(ROW_COLUMNS[:-2]))


def trajectory_rows(batch: BatchResult, task: StateTask) -> pd.DataFrame:
    """The records of every case of ``batch`` (:data:`TRAJECTORY_COLUMNS`)."""
    index = [L.OUTPUT_NAMES.index(n) for n in TRAJECTORY_COLUMNS]
    parts = []
    for i in range(len(task.cases)):
        rec = batch.records[batch.offsets[i] : batch.offsets[i + 1]]
        df = pd.DataFrame(rec[:, index], columns=list(TRAJECTORY_COLUMNS))
        df.insert(0, "case", np.int64(i))
        df.insert(0, "state", np.int64(task.state))
        df.insert(0, "guidance", task.guidance)
        parts.append(df)
    return pd.concat(parts, ignore_index=True)


def fly_state(task: StateTask) -> StateOutcome:
    """Fly every case of one state, and its undispersed (nominal) case, whose landing
    every row carries as ``nominal_*`` (one thread: the states run in parallel)."""
    dispersed = dispersed_state(task)
    cases: list[DescentCase | int] = [*task.cases, task.dispersions.nominal_case()]
    flown, hazards = fly_over_terrain(task.hazards, dispersed, cases)
    n = len(task.cases)
    batch = _head(flown, n)
    rows = case_rows(batch, task)
    for name, values in hazards.items():
        rows[name] = values[:n]
    offsets = flown.target_offsets()
    if hazards:
        # the misses are to the target flown to (the retargeted point, when it moved)
        offsets = aim_offsets(flown, hazards)
        rows["miss_m"] = offsets["distance"][:n]
        rows["horizontal_miss_m"] = offsets["horizontal"][:n]
        rows["altitude_miss_m"] = offsets["altitude"][:n]
    nominal = offsets["distance"][n]
    rows["nominal_miss_m"] = float(nominal)
    rows["nominal_touchdown_speed_mps"] = float(flown.final[n, L.O_VELR])
    if hazards:
        rows = rows[[*ROW_COLUMNS, *HAZARD_COLUMNS]]
    traj = trajectory_rows(batch, task) if task.trajectories else pd.DataFrame()
    return StateOutcome(task.state, rows, traj)


def _head(batch: BatchResult, n: int) -> BatchResult:
    """The first ``n`` trajectories of ``batch``."""
    end = int(batch.offsets[n])
    return replace(batch, values=batch.values[:n], records=batch.records[:end],
                   offsets=batch.offsets[: n + 1], final=batch.final[:n],
                   event_state=batch.event_state[:n], event_time=batch.event_time[:n],
                   event_row=batch.event_row[:n], misc=batch.misc[:n],
                   guidance=None if batch.guidance is None else batch.guidance[:n])  # fmt: skip


def refly(task: StateTask, case: int) -> BatchResult:
    """Case ``case`` (its position in ``task.cases``) of a state, flown alone with its
    records (the report's ground tracks)."""
    return fly_over_terrain(task.hazards, dispersed_state(task), [task.cases[case]])[0]


# ---- the run directory ------------------------------------------------------------------


def root_store(out: Path) -> Store:
    """The run directory (starting over removes everything it wrote)."""
    return Store(out, kind=KIND, clean=("decks", "guidance", "results.parquet",
                                        "trajectories.parquet", "report.txt", "report.json",
                                        "plots"),
                 refusals=ROOT_REFUSALS)  # fmt: skip


def guidance_dir(out: Path, guidance: str) -> Path:
    """Where guidance ``guidance``'s cases are kept."""
    return out / "guidance" / guidance


def guidance_store(out: Path, guidance: str) -> Store:
    """One guidance's sub-directory (starting over removes its decks, parts, rows)."""
    return Store(guidance_dir(out, guidance), kind=f"{KIND} guidance",
                 clean=("decks", "parts", "results.parquet", "trajectories.parquet"),
                 refusals=GUIDANCE_REFUSALS)  # fmt: skip


def guidance_parts(out: Path, guidance: str, trajectories: bool) -> Parts:
    """A guidance's finished states (``parts/state_NNNN/``)."""
    files = {"rows": "rows.parquet"}
    if trajectories:
        files["trajectories"] = "trajectories.parquet"
    return Parts(guidance_dir(out, guidance) / "parts", "state_", 4, files=files)


def deck_path(out: Path, guidance: str, state: int) -> Path:
    """The deck state ``state`` is flown from under ``guidance``."""
    return guidance_dir(out, guidance) / "decks" / f"state_{state:04d}.inp"


def _stored_identity(store: Store) -> dict[str, Any] | None:
    try:
        data = json.loads(store.manifest_path.read_text())
    except (OSError, ValueError):
        return None
    ident = data.get("identity") if isinstance(data, dict) else None
    return ident if isinstance(ident, dict) else None


def _differences(store: Store, identity: Mapping[str, Any]) -> list[str]:
    old = _stored_identity(store)
    if old is None:
        return []
    new = json.loads(json.dumps(dict(identity)))
    keys = list(new) + [k for k in old if k not in new]
    opts = store.refusals.options
    out: list[str] = []
    for key in keys:
        if old.get(key) != new.get(key):
            name = opts.get(key, key)
            simple = isinstance(new.get(key), int | float | str | bool | None) and not key.endswith(
                "sha256"
            )
            text = f"{name} {old.get(key)} there, {new.get(key)} here" if simple else name
            if text not in out:
                out.append(text)
    return out


@dataclass(frozen=True)
class RunSpec:
    """What a run flies (its identities) and how (workers, force, progress)."""

    out: Path
    identity: Mapping[str, Any]
    guidance_identity: Mapping[str, Any]
    guidance: str
    trajectories: bool
    workers: int = 1
    force: bool = False
    progress: bool = True
    states_label: str = ""
    controls_label: str = ""
    extra_manifest: Mapping[str, Any] = field(default_factory=dict)


def check_resume(spec: RunSpec) -> None:
    """Refuse, before anything is written, a directory that holds a run of other inputs
    (unless ``force``), naming the options that differ."""
    if spec.force:
        return
    root = root_store(spec.out)
    if root.manifest_path.is_file():
        try:
            kind = json.loads(root.manifest_path.read_text()).get("kind")
        except (OSError, ValueError, AttributeError):
            kind = None
        if kind != KIND:
            raise MplcliError(ROOT_REFUSALS.kind.format(root=spec.out))
        diff = _differences(root, spec.identity)
        if diff:
            raise MplcliError(ROOT_REFUSALS.changed.format(root=spec.out, keys="; ".join(diff)))
        sub = guidance_store(spec.out, spec.guidance)
        diff = _differences(sub, spec.guidance_identity)
        if diff:
            raise MplcliError(GUIDANCE_REFUSALS.changed.format(root=sub.root,
                                                               keys="; ".join(diff)))  # fmt: skip
    elif spec.out.exists() and spec.out.is_dir() and any(spec.out.iterdir()):
        raise MplcliError(str(ROOT_REFUSALS.foreign).format(root=spec.out,
                                                            path=root.manifest_path))  # fmt: skip


@dataclass(frozen=True, eq=False)
class RunResult:
    """A finished (or stopped) run: every guidance's rows in the directory."""

    out: Path
    results: pd.DataFrame
    total: int
    done_before: int
    done_now: int
    seconds: float


def _manifest(identity: Mapping[str, Any], progress: bool, **more: Any) -> dict[str, Any]:
    """A manifest; ``progress``: one that records how far its run got (a guidance's)."""
    out = {"kind": more.pop("kind", KIND), "identity": dict(identity),
           "created": datetime.now(UTC).isoformat(timespec="seconds"), **more,
           "code": code_version()}  # fmt: skip
    if progress:
        out.update(status="running", process=process_stamp())
    return out


def collate_all(out: Path) -> pd.DataFrame:
    """Every guidance's collated rows into ``results.parquet`` (and their records into
    ``trajectories.parquet`` where kept), by guidance, state and case."""
    frames, trajs = [], []
    base = out / "guidance"
    for sub in sorted(p for p in base.iterdir() if p.is_dir()) if base.is_dir() else []:
        rows = sub / "results.parquet"
        if rows.is_file():
            frames.append(pd.read_parquet(rows))
        traj = sub / "trajectories.parquet"
        if traj.is_file():
            trajs.append(pd.read_parquet(traj))
    table = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=list(ROW_COLUMNS))  # fmt: skip
    write_parquet_atomic(table, out / "results.parquet", "results")
    if trajs:
        write_parquet_atomic(pd.concat(trajs, ignore_index=True), out / "trajectories.parquet",
                             "trajectories")  # fmt: skip
    return table


def run(
    spec: RunSpec,
    tasks: Sequence[StateTask],
    open_decks: Mapping[int, str],
    on_state_done: Callable[[StateOutcome], None] | None = None,
) -> RunResult:
    """Fly every state of ``tasks`` not yet done under the spec's guidance, writing each
    state's part the moment it finishes; collate every guidance's rows at the end (also
    when interrupted: :class:`~mplcli.errors.Interrupted` says how many are saved).

    Parameters
    ----------
    spec
        Directory, identities and how to run.
    tasks
        One per state (the decks flown under the guidance).
    open_decks
        Each state's open-loop deck text, written to ``decks/``.
    on_state_done
        Called after each state's part is written (tests interrupt a run with it).
    """
    start = time.perf_counter()
    check_resume(spec)
    out = spec.out
    root = root_store(out)
    root.open(spec.identity, _manifest(spec.identity, False, states=spec.states_label,
                                       controls=spec.controls_label,
                                       **dict(spec.extra_manifest)), force=spec.force)  # fmt: skip
    for state, text in open_decks.items():
        path = out / "decks" / f"state_{state:04d}.inp"
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(text.encode(), path, "deck")
    sub = guidance_store(out, spec.guidance)
    manifest = _manifest(spec.guidance_identity, True, kind=f"{KIND} guidance",
                         guidance=spec.guidance)  # fmt: skip
    sub.open(spec.guidance_identity, manifest, force=spec.force)
    for task in tasks:
        path = deck_path(out, spec.guidance, task.state)
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            write_bytes_atomic(task.deck_text.encode(), path, "deck")
    parts = guidance_parts(out, spec.guidance, spec.trajectories)
    done = parts.done()
    todo = [t for t in tasks if t.state not in done]
    total_cases = sum(len(t.cases) for t in tasks)
    done_cases = sum(len(t.cases) for t in tasks if t.state in done)
    finished = 0
    executor = Executor("local", max(1, min(spec.workers, len(todo) or 1)))
    outputs = {"rows": sub.root / "results.parquet"}
    if spec.trajectories:
        outputs["trajectories"] = sub.root / "trajectories.parquet"
    within = [0, 0]
    with sub.interruptible(len(tasks), lambda: len(parts.done()), "states"):
        try:
            with (
                progress_bar(total_cases, f"closed-loop {spec.guidance}", "case",
                             enabled=spec.progress, initial=done_cases) as bar,
                contextlib.closing(executor.map(fly_state, todo)) as stream,
            ):  # fmt: skip
                for outcome in stream:
                    frames = {"rows": outcome.rows}
                    if spec.trajectories:
                        frames["trajectories"] = outcome.trajectories
                    parts.write_frames(outcome.state, frames)
                    finished += 1
                    within[0] += int((outcome.rows["miss_m"] <= 10.0).sum())
                    within[1] += len(outcome.rows)
                    bar.update(len(outcome.rows), f"<=10 m: {within[0]}/{within[1]} now")
                    if on_state_done is not None:
                        on_state_done(outcome)
        finally:
            ids = [t.state for t in tasks if t.state in parts.done()]
            parts.collate(outputs, ids)
            results = collate_all(out)
            sub.finish(manifest, len(ids) == len(tasks), time.perf_counter() - start,
                       states_done=len(ids))  # fmt: skip
    return RunResult(out, results, len(tasks), len(done), finished, time.perf_counter() - start)


# ---- statistics --------------------------------------------------------------------------


def _quantile(values: Array, q: float) -> float | None:
    return float(np.quantile(values, q)) if values.size else None


def summarize(rows: pd.DataFrame) -> dict[str, Any]:
    """One guidance's figures: cases, percent within 100 m and 10 m, at <= 1 m/s (and
    both), miss and touchdown-speed quantiles, propellant, maxima."""
    miss = rows["miss_m"].to_numpy(float)
    speed = rows["touchdown_speed_mps"].to_numpy(float)
    prop = rows["propellant_used_n"].to_numpy(float)
    n = int(miss.size)

    def pct(mask: NDArray[np.bool_]) -> float | None:
        return round(100.0 * float(mask.mean()), 2) if n else None

    out: dict[str, Any] = {
        "cases": n,
        "states": int(rows["state"].nunique()) if n else 0,
        "ended_ok": int((rows["status"] == "ok").sum()),
    }
    for level in MISS_LEVELS_M:
        out[f"percent_within_{level:g}m"] = pct(miss <= level)
    out[f"percent_at_most_{SPEED_LEVEL_MPS:g}mps"] = pct(speed <= SPEED_LEVEL_MPS)
    out["percent_within_10m_and_1mps"] = pct((miss <= 10.0) & (speed <= SPEED_LEVEL_MPS))
    out["miss_m"] = {"median": _quantile(miss, 0.5), "p90": _quantile(miss, 0.9),
                     "p99": _quantile(miss, 0.99), "max": _quantile(miss, 1.0)}  # fmt: skip
    out["touchdown_speed_mps"] = {"median": _quantile(speed, 0.5), "p90": _quantile(speed, 0.9),
                                  "max": _quantile(speed, 1.0)}  # fmt: skip
    out["propellant_used_n"] = {"mean": float(prop.mean()) if n else None,
                                "max": _quantile(prop, 1.0)}  # fmt: skip
    out["propellant_left_min_n"] = _quantile(rows["propellant_left_n"].to_numpy(float), 0.0)
    for name in ("max_tilt_deg", "max_q_pa", "max_bank_deg"):
        out[name] = _quantile(rows[name].dropna().to_numpy(float), 1.0)
    cycles = rows["guidance_cycles"].to_numpy(float)
    out["guidance_cycles_mean"] = float(cycles.mean()) if n else None
    per_cycle = (rows["guidance_us_per_cycle"].dropna().to_numpy(float)
                 if "guidance_us_per_cycle" in rows else np.zeros(0))  # fmt: skip
    out["guidance_us_per_cycle"] = {"median": _quantile(per_cycle, 0.5),
                                    "p99": _quantile(per_cycle, 0.99),
                                    "max": _quantile(per_cycle, 1.0)}  # fmt: skip
    if "on_hazard" in rows and n and rows["on_hazard"].notna().all():
        out["hazards"] = hazard_summary(rows)
    if "nominal_miss_m" in rows:
        per_state = rows.drop_duplicates("state")
        nm = per_state["nominal_miss_m"].to_numpy(float)
        nv = per_state["nominal_touchdown_speed_mps"].to_numpy(float)
        out["nominal"] = {
            **{f"percent_within_{level:g}m": _percent(nm <= level) for level in MISS_LEVELS_M},
            f"percent_at_most_{SPEED_LEVEL_MPS:g}mps": _percent(nv <= SPEED_LEVEL_MPS),
            "miss_m": {"median": _quantile(nm, 0.5), "max": _quantile(nm, 1.0)},
        }
    return out


def hazard_summary(rows: pd.DataFrame) -> dict[str, Any]:
    """The hazard figures of one guidance's rows over a terrain: percent on safe ground,
    percent retargeted, the median retargeting distance over all cases and over those that
    moved, and the cases whose target was kept for want of a safe reachable spot or of a
    jettison (NaN ``retarget_m`` under avoidance)."""
    on = rows["on_hazard"].to_numpy(float)
    moved = rows["retarget_m"].to_numpy(float)
    avoided = bool(np.isfinite(moved).any())
    finite = moved[np.isfinite(moved)]
    out: dict[str, Any] = {
        "percent_on_safe_ground": _percent(on == 0.0),
        "on_hazard": int((on != 0.0).sum()),
        "percent_retargeted": _percent(np.nan_to_num(moved) > 0.0) if avoided else None,
        "retarget_median_m": _quantile(finite, 0.5) if avoided else None,
        "retarget_moved_median_m": _quantile(finite[finite > 0.0], 0.5) if avoided else None,
        "retarget_max_m": _quantile(finite, 1.0) if avoided else None,
        "no_safe_spot": int(np.isnan(moved).sum()) if avoided else None,
    }
    return out


def _percent(mask: NDArray[np.bool_]) -> float | None:
    return round(100.0 * float(mask.mean()), 2) if mask.size else None


def worst_cases(rows: pd.DataFrame, count: int) -> pd.DataFrame:
    """The ``count`` cases with the largest miss (ties: by state, case)."""
    order = rows.sort_values(["miss_m", "state", "case"], ascending=[False, True, True],
                             kind="stable")  # fmt: skip
    return order.head(count).reset_index(drop=True)
