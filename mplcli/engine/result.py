"""Flown trajectories: one (:class:`Trajectory`) or a batch (:class:`BatchResult`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from mplcli.engine import layout as L
from mplcli.engine.guidance import NG
from mplcli.engine.integrator import MISC_NAMES
from mplcli.engine.program import FlightProgram
from mplcli.engine.stepping import EXTREMA_NAMES
from mplcli.environment.geodesy import distance_m

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

_EV_STATUS = {L.EV_FIRED: "fired", L.EV_SKIPPED: "skipped", L.EV_NOT_REACHED: "not reached"}
_M = {name: i for i, name in enumerate(MISC_NAMES)}


@dataclass(frozen=True)
class EventRecord:
    """What happened to one event: ``status`` is fired, skipped or not reached."""

    number: float
    label: str
    kind: str
    status: str
    time: float
    row: int


def target_offsets(final: np.ndarray, misc: np.ndarray) -> dict[str, np.ndarray]:
    """Distances (m) from final states ``(n, NOUT)`` to each trajectory's target.

    ``distance``: straight line to the point (lonref, latrefgd, altref); ``horizontal``:
    between the two points carried to the target altitude; ``altitude``: gdalt - altref.
    The spheroid is each batch's deck's (``re``, ``rp``; see :mod:`mplcli.environment.geodesy`).
    """
    re = float(misc[0, _M["re"]])
    rp = float(misc[0, _M["rp"]])
    lat, lon, alt = final[:, L.O_GDLAT], final[:, L.O_LONG], final[:, L.O_GDALT]
    tlon, tlat, talt = misc[:, _M["lonref"]], misc[:, _M["latrefgd"]], misc[:, _M["altref"]]
    return {
        "distance": distance_m(lat, lon, alt, tlat, tlon, talt, re, rp),
        "horizontal": distance_m(lat, lon, talt, tlat, tlon, talt, re, rp),
        "altitude": alt - talt,
    }


def _ground(misc_row: np.ndarray, s0: np.ndarray) -> str:
    """What the impact stop tested: the ground of the program's settings ``s0``."""
    kind = s0[L.S_TRNKIND]
    if kind == L.TRN_ALTREF:
        return f"gdalt fell through altref = {misc_row[_M['altref']]:g} m"
    if kind == L.TRN_FLAT:
        return f"gdalt fell through the flat ground at {s0[L.S_TRNLEV]:g} m"
    return "hagl fell through 0 (the terrain)"


def _reason(status: int, t: float, last_event: str, misc_row: np.ndarray,
            s0: np.ndarray) -> str:  # fmt: skip
    if status == L.ST_OK:
        return f"final event {last_event} fired at t = {t:.6g} s"
    if status == L.ST_IMPACT:
        return (
            f"ground impact: {_ground(misc_row, s0)} at t = {t:.6g} s before the final "
            f"event (last event fired: {last_event})"
        )
    if status == L.ST_ALTMIN:
        return f"gdalt fell through altmin at t = {t:.6g} s (last event fired: {last_event})"
    if status == L.ST_ALTMAX:
        return f"gdalt rose through altmax at t = {t:.6g} s (last event fired: {last_event})"
    if status == L.ST_MAXTIM:
        return f"time reached maxtim = {t:.6g} s (last event fired: {last_event})"
    if status == L.ST_NAN:
        return f"the state became non-finite after t = {t:.6g} s (last event: {last_event})"
    return f"more than {L.MAX_STEPS} integration steps (t = {t:.6g} s)"


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One flown trajectory: the recorded rows, the events and how the run ended.

    ``columns`` maps every name of :data:`.layout.OUTPUT_NAMES` to an array over the rows
    (SI units, angles in degrees): one row at the start, at every ``pinc`` seconds, at every
    event (after its inputs apply), at a propellant cut-off, and at the stop.
    """

    columns: Mapping[str, np.ndarray]
    events: tuple[EventRecord, ...]
    status: str
    reason: str
    steps: int
    rk4_calls: int
    cutoff_time: float | None
    final: Mapping[str, float]
    target: tuple[float, float, float]
    planet: tuple[float, float]
    deck_path: str
    deck_sha256: str
    #: The guidance memory the law left (:data:`.guidance.NG` floats; zeros without a law).
    guidance: np.ndarray = field(default_factory=lambda: np.zeros(NG))
    #: Closed-loop guidance cycles flown.
    guidance_cycles: int = 0
    #: Time spent in the guidance law over those cycles (s; it varies from run to run).
    guidance_seconds: float = 0.0
    #: The extrema measured on every accepted step (:meth:`BatchResult.extrema`).
    extrema: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def touchdown_speed_mps(self) -> float:
        """Planet-relative speed at the end of the run."""
        return float(self.final["velr"])

    @property
    def propellant_used_n(self) -> float:
        """Propellant weight used (N): initial ``wprop`` minus final, plus any re-fills."""
        wprop = self.columns["wprop"]
        drops = np.diff(wprop)
        return float(-drops[drops < 0].sum()) if len(wprop) > 1 else 0.0

    def target_offset(self) -> dict[str, float]:
        """``distance``, ``horizontal`` and ``altitude`` offsets (m) to the target."""
        final = np.array([[self.final[n] for n in L.OUTPUT_NAMES]])
        misc = np.zeros((1, len(MISC_NAMES)))
        misc[0, _M["lonref"]], misc[0, _M["latrefgd"]], misc[0, _M["altref"]] = self.target
        misc[0, _M["re"]], misc[0, _M["rp"]] = self.planet
        return {k: float(v[0]) for k, v in target_offsets(final, misc).items()}

    def event(self, number: float) -> EventRecord:
        """The record of event ``number``."""
        for ev in self.events:
            if ev.number == number:
                return ev
        raise KeyError(number)

    def state_at(self, number: float) -> dict[str, float] | None:
        """Outputs recorded when event ``number`` fired (``None`` if it did not)."""
        ev = self.event(number)
        if ev.row < 0:
            return None
        return {n: float(self.columns[n][ev.row]) for n in L.OUTPUT_NAMES}

    def to_pandas(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame({n: np.asarray(self.columns[n]) for n in L.OUTPUT_NAMES})


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Trajectories flown together; row ``i`` of every array belongs to trajectory ``i``.

    ``status`` holds the status codes (:data:`.layout.STATUS_NAMES`), ``final`` the outputs
    at the stop ``(n, NOUT)``, ``event_state`` / ``event_time`` / ``event_row`` per event,
    ``misc`` the kernel's counters and per-step extrema (:data:`.integrator.MISC_NAMES`,
    :attr:`extrema`), ``guidance`` the closed-loop guidance memory ``(n, NG)`` each
    trajectory's law left (zeros without a law; see :mod:`.guidance`). Records of
    trajectory ``i`` are ``records[offsets[i]:offsets[i + 1]]``.
    """

    program: FlightProgram
    values: np.ndarray
    records: np.ndarray
    offsets: np.ndarray
    final: np.ndarray
    event_state: np.ndarray
    event_time: np.ndarray
    event_row: np.ndarray
    misc: np.ndarray
    guidance: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.guidance is None:
            object.__setattr__(self, "guidance", np.zeros((len(self.final), NG)))

    @property
    def guidance_cycles(self) -> np.ndarray:
        """Closed-loop guidance cycles flown per trajectory."""
        return self.misc[:, _M["guidance_cycles"]].astype(np.int64)

    @property
    def guidance_seconds(self) -> np.ndarray:
        """Time spent in the guidance law per trajectory (s, summed over its cycles; 0
        without cycles, NaN where the machine has no cycle counter). Measured with the
        processor's cycle counter around each call of the law: the one output that
        differs from run to run."""
        return np.asarray(self.misc[:, _M["guidance_seconds"]], dtype=float)

    @property
    def extrema(self) -> dict[str, np.ndarray]:
        """Per trajectory, the extrema the flight loop measured on every accepted step
        (:data:`.stepping.EXTREMA_NAMES`: ``max_q_pa``, ``max_bank_lifting_deg``,
        ``max_bank_thrusting_deg``, ``min_eta_thrusting``, ``max_eta_thrusting``,
        ``max_tilt_thrusting_deg``, ``min_gdalt_m``, ``min_wprop_n``, ``min_hagl_m``; NaN
        where the phase never occurred), not only on the recorded rows."""
        return {name: np.asarray(self.misc[:, _M[name]], dtype=float) for name in EXTREMA_NAMES}

    def __len__(self) -> int:
        return int(self.final.shape[0])

    @property
    def status(self) -> np.ndarray:
        return self.misc[:, _M["status"]].astype(np.int64)

    @property
    def status_names(self) -> list[str]:
        return [L.STATUS_NAMES[int(c)] for c in self.status]

    @property
    def ok(self) -> np.ndarray:
        return self.status == L.ST_OK

    @property
    def steps(self) -> np.ndarray:
        """RK4 steps per trajectory (not counting the re-integrations that locate events)."""
        return self.misc[:, _M["steps"]].astype(np.int64)

    def column(self, name: str) -> np.ndarray:
        """Final value of output ``name`` for every trajectory."""
        return self.final[:, L.OUTPUT_NAMES.index(name)]

    def event_times(self, number: float) -> np.ndarray:
        """Firing time of event ``number`` per trajectory (NaN where it did not fire)."""
        idx = [e.number for e in self.program.events].index(number)
        return self.event_time[:, idx]

    def target_offsets(self) -> dict[str, np.ndarray]:
        """Distances (m) from each final state to its target (see :func:`target_offsets`)."""
        return target_offsets(self.final, self.misc)

    def reason(self, i: int) -> str:
        return _reason(int(self.status[i]), float(self.final[i, L.O_TIME]),
                       self._last_event(i), self.misc[i], self.program.arrays["s0"])  # fmt: skip

    def _last_event(self, i: int) -> str:
        fired = np.flatnonzero(self.event_state[i] == L.EV_FIRED)
        if not len(fired):
            return "-"
        return self.program.events[int(fired[-1])].label

    def trajectory(self, i: int) -> Trajectory:
        """Trajectory ``i`` as a :class:`Trajectory`."""
        rows = self.records[self.offsets[i] : self.offsets[i + 1]]
        columns = MappingProxyType({n: rows[:, k].copy() for k, n in enumerate(L.OUTPUT_NAMES)})
        events = tuple(
            EventRecord(
                number=info.number,
                label=info.label,
                kind="primary" if info.kind == 0 else "secondary",
                status=_EV_STATUS[int(self.event_state[i, e])],
                time=float(self.event_time[i, e]),
                row=int(self.event_row[i, e]),
            )
            for e, info in enumerate(self.program.events)
        )
        cutoff = float(self.misc[i, _M["cutoff_time"]])
        m = self.misc[i]
        return Trajectory(
            columns=columns,
            events=events,
            status=L.STATUS_NAMES[int(self.status[i])],
            reason=self.reason(i),
            steps=int(m[_M["steps"]]),
            rk4_calls=int(m[_M["rk4_calls"]]),
            cutoff_time=None if np.isnan(cutoff) else cutoff,
            final=MappingProxyType(
                {n: float(self.final[i, k]) for k, n in enumerate(L.OUTPUT_NAMES)}
            ),  # fmt: skip
            target=(float(m[_M["lonref"]]), float(m[_M["latrefgd"]]), float(m[_M["altref"]])),
            planet=(float(m[_M["re"]]), float(m[_M["rp"]])),
            deck_path=self.program.deck_path,
            deck_sha256=self.program.deck_sha256,
            guidance=np.array(self.guidance[i]) if self.guidance is not None else np.zeros(NG),
            guidance_cycles=int(m[_M["guidance_cycles"]]),
            guidance_seconds=float(m[_M["guidance_seconds"]]),
            extrema=MappingProxyType({n: float(m[_M[n]]) for n in EXTREMA_NAMES}),
        )
