"""The flight loop: RK4 or Dormand-Prince steps, events as POST runs them, stops, records.

One trajectory is flown by :func:`fly_one`; :func:`fly_many` flies a batch by calling it
for each row of a values matrix, so a batch and trajectories flown alone give identical
numbers. Both are numba-compiled; ``NUMBA_DISABLE_JIT=1`` runs them as plain Python.

**Steps.** RK4 with step ``dt`` (the setting in force). A step is shortened so it ends
exactly on the next output time (multiples of ``pinc`` from the start), on ``maxtim``, and
on the firing time of any armed event whose criterion is ``time`` or ``tdurp`` (their
crossing time is known in advance). After an event the next step starts at the event.

**Error-controlled steps** (``npc(2) = 2``, ``3``, ``4`` or ``5``: relative tolerance
1e-9, 1e-8, 1e-7 or 1e-6 per step). Dormand-Prince 5(4) (six derivative evaluations per
step, the last shared with the next step) replaces RK4; ``dt`` is only the first step's
proposal. A step is accepted when every component's error estimate is within
``rtol (1 + |y|)``, otherwise retried shorter (by ``max(0.2, 0.9 err^-1/5)``) but never
shorter than ``dt`` (a step of ``dt`` is taken whatever its estimate: where the
right-hand side switches with the state, as the lift direction of a near-vertical descent
does, the error control would otherwise creep); the next proposal grows by up to 5x.
Steps are shortened to land on output times, ``maxtim`` and time events exactly as with
RK4, and crossings are found the same way, each trial step a Dormand-Prince step from the
step's start, so events land as exactly. The default (``npc(2) = 1``, or unset) is
fixed-step RK4.

**Events.** Event 0 (the deck's first) fires at the start. Then the armed set is the
*next primary event* (the first primary after the last primary fired) plus *one secondary
event*: the first secondary after the last primary fired, then, once it fires, the
secondary right after it in the deck, and so on (a chain, in deck order, up to the next
primary). When the next primary fires, every secondary between it and the previous
primary that has not fired is marked skipped. ``tdurp`` is the time since the most recent
event of either kind.

An armed event fires when its criterion crosses its value (either direction) during a
step: the step is re-integrated from its start with the length found by the Illinois
(modified regula falsi) method on the step length until the criterion is within
``1e-12 * max(1, |value|)`` of the value or the bracket is shorter than 1e-10 s. A
``time``/``tdurp`` criterion fires when reached, or at once if it is already passed when
the event is armed (a ``tdurp = 0`` event fires immediately). Any other criterion already
within tolerance of its value when armed fires at once. Several events due at the same
instant fire one after another: the armed secondary first, then the primary.

**Stops.** The run ends ``ok`` when a final event fires (``endprb``, ``endjob``, or the
``fesn`` event; if no event is marked, the deck's last). Otherwise it stops with status
``impact`` (the vehicle falls through the ground, ``hagl`` through 0: over the default
flat ground ``gdalt`` through ``altref``, the landing surface; over ``'flat level=H'``
``gdalt`` through ``H``; over a grid ``hagl`` itself, so a grid's ``hagl`` is computed at
every step's end, and where it is NaN, off the grid, there is no impact), ``altmin``
(falls through ``altmin``), ``altmax`` (rises through ``altmax``), ``maxtim`` (time reaches
``maxtim``), ``nan`` (a non-finite state) or ``steps`` (more than
:data:`.layout.MAX_STEPS` steps). Altitude stops land on the crossing like events; when an
event and a stop fall on the same instant the event fires first.

**Closed-loop guidance** (``guidm`` not 0, see :mod:`.guidance`). An event that sets
``guidm`` to a law code runs a guidance cycle at once (after its inputs apply) and
starts the schedule ``t_k = t_event + k / guidhz``; steps are shortened to land on each
``t_k`` like time events, and a cycle runs there (after any event due at that instant).
Other events do not re-sync the schedule; an event that sets ``guidm = 0`` stops it. A
cycle hands the law the navigated state (the true ``y[0:6]`` plus the navigation error
``navb`` + ``navs`` x noise, north-east-down at the true position, rotated into the
planet-fixed frame; the noise's draw for cycle ``n`` of the flight is a pure function of
``(navsd, n, component)``), and each command the law flags becomes its steering channel's
constant from that time (bank, throttle, yaw, pitch, roll). The law's memory ``gm`` and
the count of cycles (``misc`` column ``guidance_cycles``) are returned, and the time
spent in the law (``guidance_seconds``, summed over the cycles: the kernel counts the
processor's cycle counter, :func:`.api.run_kernel` turns it into seconds; it is the one
output that differs from run to run).

**Extrema** (``misc`` columns :data:`.stepping.EXTREMA_NAMES`). Every state the loop
accepts (the start, every integration step's end, every event before and after its
inputs apply, every record, a propellant cut-off and the stop) is folded into the
largest dynamic pressure, the largest ``|bnkang|`` while lifting (the lift coefficient in
force non-zero) and while thrusting (thrust > 0), the smallest and largest ``eta`` and the
largest thrust tilt from the local vertical while thrusting, and the smallest ``gdalt``,
``wprop`` and ``hagl``: limits are measured on every step, not on the ``pinc`` records
only. The bookkeeping reads the outputs the loop computes anyway; it changes no other
number.

**Propellant.** While engine 1 burns and draws from the tanks (``iwpf(1) = 1``), the
instant ``wprop`` reaches 0 is found like an event; the engine is then cut for the rest
of the flight and a record is written.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mplcli._jit import loop_options
from mplcli.engine.dynamics import (
    derivs,
    initial_state,
    planet_constants,
    range_frame,
    resolve_tables,
)
from mplcli.engine.guidance import NCMD
from mplcli.engine.layout import (
    EV_FIRED,
    EV_NOT_REACHED,
    EV_SKIPPED,
    F_JN,
    LEVEL_FULL,
    LEVEL_OUTPUTS,
    LEVEL_STAGE,
    MAX_STEPS,
    NF,
    NOUT,
    NROLE,
    NS,
    NY,
    O_GDALT,
    O_HAGL,
    O_TDURP,
    O_WPROP,
    S_ALTMAX,
    S_ALTMIN,
    S_ALTREF,
    S_CUTOFF,
    S_DIAMP1,
    S_DT,
    S_GO,
    S_GUIDHZ,
    S_GUIDM,
    S_IENG,
    S_IWPF,
    S_J2,
    S_LATREF,
    S_LONREF,
    S_MAXTIM,
    S_NMAX,
    S_NPC2,
    S_NPC16,
    S_PINC,
    S_RE,
    S_RP,
    S_RTOL,
    S_TIME,
    S_TRNKIND,
    S_TRNLEV,
    S_WGTSG,
    S_WJETT,
    S_WPROPI,
    ST_ALTMAX,
    ST_ALTMIN,
    ST_IMPACT,
    ST_MAXTIM,
    ST_NAN,
    ST_OK,
    ST_RUNNING,
    ST_STEPS,
    T_HDR,
    TRN_ALTREF,
    TRN_FLAT,
    TRN_LATLON,
    Y_DIAMP,
    Y_MASS,
    Y_WPROP,
)  # fmt: skip
from mplcli.engine.stepping import (
    EXTREMA_NAMES,
    METHOD_DP54,
    METHOD_RK4,
    NX,
    advance,
    apply_event,
    criterion,
    crossing,
    dp5,
    dp_error,
    finish_extrema,
    guidance_cycle,
    is_time,
    level_of,
    measure,
    next_primary,
    push,
    reset_channels,
    rk4,
    secondary_after,
    start_extrema,
)

#: Columns of the per-trajectory ``misc`` output.
MISC_NAMES = ("status", "steps", "rk4_calls", "cutoff_time", "lonref", "latrefgd", "altref",
              "re", "rp", "guidance_cycles", "guidance_seconds", *EXTREMA_NAMES)  # fmt: skip
NMISC = len(MISC_NAMES)
_X0 = MISC_NAMES.index(EXTREMA_NAMES[0])  # the extrema's first misc column

# candidate kinds in the crossing search, in priority order
_K_SEC, _K_PRI, _K_CUT, _K_IMPACT, _K_ALTMIN, _K_ALTMAX = range(6)


@njit(**loop_options)
def fly_one(
    ev_kind, ev_crit, ev_vcol, ev_final, ev_number, ev_reset,
    asg_ptr, asg_slot, asg_op, asg_vcol, tas_ptr, tas_role, tas_tid, hdr, pool, s0,
    values, record, ev_state, ev_time, ev_row, final, misc, gm,
):  # fmt: skip
    """Fly one trajectory.

    Returns ``(records, n_records)``; fills ``ev_state``, ``ev_time``, ``ev_row`` (per
    event), ``final`` (the outputs at the stop), ``misc`` (:data:`MISC_NAMES`) and ``gm``
    (the guidance memory, :data:`.guidance.NG` floats). The structure arrays are those of
    :class:`.program.FlightProgram`; ``values`` is one row.
    """
    n_ev = ev_kind.shape[0]
    f = np.zeros(NF)
    f[:NS] = s0
    ti = np.empty(T_HDR + hdr.size, np.int64)
    ti[:T_HDR] = 0
    ti[:NROLE] = -1
    ti[T_HDR:] = hdr.ravel()
    o = np.zeros(NOUT)
    o_end = np.zeros(NOUT)
    w = np.zeros((13, NY))
    y = np.zeros(NY)
    k1 = np.zeros(NY)
    ynew = np.zeros(NY)
    k1new = np.zeros(NY)
    rec = np.empty((256 if record else 16, NOUT))
    nrec = 0
    nav = np.zeros(6)
    ext = np.empty(NX)  # the extrema (EXTREMA_NAMES), folded in at every accepted state
    start_extrema(ext)
    cmd = np.zeros(NCMD)
    cmd_set = np.zeros(NCMD, np.int64)
    for i in range(gm.shape[0]):
        gm[i] = 0.0
    ncycles = 0  # guidance cycles flown
    gticks = 0  # cycle-counter ticks spent in the guidance law
    g_t0 = 0.0  # the guidance schedule: t_g = g_t0 + g_k / guidhz
    g_k = 0
    t_g = math.inf
    for e in range(n_ev):
        ev_state[e] = EV_NOT_REACHED
        ev_time[e] = np.nan
        ev_row[e] = -1
    misc[3] = np.nan

    # --- event 0: settings, initial state, steering laws, range frame
    apply_event(0, values, asg_ptr, asg_slot, asg_op, asg_vcol, tas_ptr, tas_role, tas_tid, f, ti,
           y, False)  # fmt: skip
    resolve_tables(f, ti, pool)
    planet_constants(f)
    nmax = 1
    for j in range(7):
        f[F_JN + 2 + j] = f[S_J2 + j]
        if f[S_J2 + j] != 0.0:
            nmax = 2 + j
    f[S_NMAX] = 1.0 if f[S_NPC16] == 1.0 else float(nmax)
    initial_state(f, y)
    y[Y_MASS] = (f[S_WGTSG] - f[S_WJETT]) / f[S_GO]
    y[Y_WPROP] = f[S_WPROPI]
    y[Y_DIAMP] = f[S_DIAMP1]
    t = f[S_TIME]
    t_start = t
    t_ev = t
    evn = ev_number[0]
    reset_channels(f, ev_reset, 0, t)
    derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_OUTPUTS, o, k1)
    range_frame(f, o)
    if f[S_GUIDM] != 0.0:
        gticks += guidance_cycle(t, y, f, o, gm, ncycles, nav, cmd, cmd_set)
        ncycles += 1
        g_t0 = t
        g_k = 1
        t_g = t + 1.0 / f[S_GUIDHZ]
    derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_FULL, o, k1)
    measure(ext, t, f, ti, o)
    ev_state[0] = EV_FIRED
    ev_time[0] = t
    rec, nrec = push(rec, nrec, o)
    ev_row[0] = 0

    status = ST_OK if ev_final[0] == 1 else ST_RUNNING
    cur_p = 0
    next_p = next_primary(ev_kind, 0)
    sec = secondary_after(ev_kind, 0, next_p)
    pinc = f[S_PINC]
    kp = 1
    t_print = t_start + pinc
    nsteps = 0
    ncalls = 0
    k1_ok = True  # k1 and o (to the level the armed criteria need) describe (t, y)
    method = METHOD_DP54 if f[S_NPC2] == 2.0 else METHOD_RK4
    rtol = f[S_RTOL]
    h_adapt = f[S_DT]  # the error-controlled step's next proposal
    forced = -1  # an event whose crossing the last step landed on

    while status == ST_RUNNING:
        # --- events due now, fired one at a time (each may arm the next)
        while True:
            if not k1_ok:
                derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_OUTPUTS, o, k1)
                k1_ok = True
                measure(ext, t, f, ti, o)  # a landed crossing, a guidance cycle, a cut-off
            due = forced
            forced = -1
            for cand in (sec, next_p):
                if cand < 0 or due >= 0:
                    continue
                code = ev_crit[cand]
                value = values[ev_vcol[cand]]
                if is_time(code):
                    now = t - t_ev if code == O_TDURP else t
                    if now >= value - 1e-9:
                        due = cand
                else:
                    if level_of(code) == LEVEL_FULL:
                        cval = criterion(code, t, y, f, ti, pool, t_ev, evn, o, w[7])
                        derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_OUTPUTS, o, k1)
                    else:
                        cval = o[code]
                    if abs(cval - value) <= 1e-9 * max(1.0, abs(value)):
                        due = cand
            if due < 0:
                break
            apply_event(due, values, asg_ptr, asg_slot, asg_op, asg_vcol, tas_ptr, tas_role,
                   tas_tid, f, ti, y, True)  # fmt: skip
            resolve_tables(f, ti, pool)
            reset_channels(f, ev_reset, due, t)
            t_ev = t
            evn = ev_number[due]
            sets_law = False
            for k in range(asg_ptr[due], asg_ptr[due + 1]):
                if asg_slot[k] == S_GUIDM:
                    sets_law = True
            if sets_law:
                if f[S_GUIDM] != 0.0:
                    derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_OUTPUTS, o, k1)
                    gticks += guidance_cycle(t, y, f, o, gm, ncycles, nav, cmd, cmd_set)
                    ncycles += 1
                    g_t0 = t
                    g_k = 1
                    t_g = t + 1.0 / f[S_GUIDHZ]
                else:
                    t_g = math.inf
            ev_state[due] = EV_FIRED
            ev_time[due] = t
            if ev_kind[due] == 0:
                for e in range(cur_p + 1, due):
                    if ev_state[e] == EV_NOT_REACHED:
                        ev_state[e] = EV_SKIPPED
                cur_p = due
                next_p = next_primary(ev_kind, due)
            sec = secondary_after(ev_kind, due, next_p)
            if f[S_PINC] != pinc:
                pinc = f[S_PINC]
                if pinc > 0.0:
                    kp = int(math.floor((t - t_start) / pinc + 1e-9)) + 1
                    t_print = t_start + kp * pinc
            derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_FULL, o, k1)
            measure(ext, t, f, ti, o)
            rec, nrec = push(rec, nrec, o)
            ev_row[due] = nrec - 1
            if ev_final[due] == 1:
                status = ST_OK
                break
        if status != ST_RUNNING:
            break
        # --- a guidance cycle due now (o is valid at (t, y))
        if f[S_GUIDM] != 0.0 and t >= t_g - 1e-9:
            gticks += guidance_cycle(t, y, f, o, gm, ncycles, nav, cmd, cmd_set)
            ncycles += 1
            g_k += 1
            t_g = g_t0 + g_k / f[S_GUIDHZ]
            k1_ok = False
            continue
        maxtim = f[S_MAXTIM]
        if t >= maxtim - 1e-12:
            status = ST_MAXTIM
            break
        if nsteps >= MAX_STEPS:
            status = ST_STEPS
            break

        # --- monitors at the step start (o is valid at (t, y))
        trn = f[S_TRNKIND]
        lvl = LEVEL_STAGE if trn < TRN_LATLON else LEVEL_OUTPUTS  # a grid's impact: hagl
        g_sec = 0.0
        g_pri = 0.0
        for cand in (sec, next_p):
            if cand >= 0 and not is_time(ev_crit[cand]):
                code = ev_crit[cand]
                lvl = max(lvl, min(level_of(code), LEVEL_OUTPUTS))
                if level_of(code) == LEVEL_FULL:
                    cval = criterion(code, t, y, f, ti, pool, t_ev, evn, o, w[7])
                    derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_OUTPUTS, o, k1)
                else:
                    cval = o[code]
                if cand == sec:
                    g_sec = cval - values[ev_vcol[cand]]
                else:
                    g_pri = cval - values[ev_vcol[cand]]
        alt0 = o[O_GDALT]
        hagl0 = o[O_HAGL]  # valid over a grid (every step's end computes it there)
        wprop0 = o[O_WPROP]
        burning = f[S_IENG] == 1.0 and f[S_IWPF] == 1.0 and f[S_CUTOFF] == 0.0
        if burning and wprop0 <= 0.0:
            f[S_CUTOFF] = 1.0
            misc[3] = t
            derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_FULL, o, k1)
            measure(ext, t, f, ti, o)
            rec, nrec = push(rec, nrec, o)
            k1_ok = False
            continue

        # --- step length: dt, shortened to land on output times, maxtim and time events
        h = f[S_DT] if method == METHOD_RK4 else math.inf  # the error control picks its own
        t_end = t + h
        if pinc > 0.0 and t_print - t < h:
            h = t_print - t
            t_end = t_print
        if maxtim - t < h:
            h = maxtim - t
            t_end = maxtim
        for cand in (sec, next_p):
            if cand >= 0 and is_time(ev_crit[cand]):
                value = values[ev_vcol[cand]]
                tf = t_ev + value if ev_crit[cand] == O_TDURP else value
                if tf - t < h:
                    h = tf - t
                    t_end = tf
        if f[S_GUIDM] != 0.0 and t_g - t < h:
            h = t_g - t
            t_end = t_g
        if h < 0.0:
            h = 0.0
            t_end = t
        if method == METHOD_DP54:
            # error control: try the proposal (or less, to land on the times above),
            # shrink until the error estimate is within tolerance
            clipped = h <= h_adapt
            h_floor = min(h, f[S_DT])  # never shorter than RK4's step, but to land on times
            if not clipped:
                h = h_adapt
                t_end = t + h
            rejected = False
            while True:
                dp5(t, y, h, k1, f, ti, pool, t_ev, evn, o, w, ynew)
                ncalls += 1
                finite = True
                for i in range(NY):
                    if not math.isfinite(ynew[i]):
                        finite = False
                err = math.inf
                if finite:
                    derivs(t_end, ynew, f, ti, pool, t_ev, evn, lvl, o_end, k1new)
                    err = dp_error(y, ynew, h, k1, k1new, w, rtol)
                if (finite and err <= 1.0) or h <= h_floor:
                    break
                rejected = True
                h = max(h_floor, h * (max(0.2, 0.9 * err**-0.2) if finite else 0.2))
                t_end = t + h
            if not finite:
                status = ST_NAN
                break
            grow = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err**-0.2))
            if rejected:
                grow = min(grow, 1.0)
            if rejected or not clipped or h * grow > h_adapt:
                h_adapt = max(h * grow, f[S_DT])
        else:
            rk4(t, y, h, k1, f, ti, pool, t_ev, evn, o, w, ynew)
            ncalls += 1
            finite = True
            for i in range(NY):
                if not math.isfinite(ynew[i]):
                    finite = False
            if not finite:
                status = ST_NAN
                break
            derivs(t_end, ynew, f, ti, pool, t_ev, evn, lvl, o_end, k1new)

        # --- crossings during the step, earliest first (ties: priority order)
        best_h = h + 1.0
        best_kind = -1
        for kind in range(6):
            code = O_GDALT
            value = 0.0
            g0 = 0.0
            if kind == _K_SEC or kind == _K_PRI:
                cand = sec if kind == _K_SEC else next_p
                if cand < 0 or is_time(ev_crit[cand]):
                    continue
                code = ev_crit[cand]
                value = values[ev_vcol[cand]]
                g0 = g_sec if kind == _K_SEC else g_pri
                if level_of(code) == LEVEL_FULL:
                    g1 = criterion(code, t_end, ynew, f, ti, pool, t_ev, evn, o, w[7]) - value
                else:
                    g1 = o_end[code] - value
                if not ((g0 < 0.0 and g1 >= 0.0) or (g0 > 0.0 and g1 <= 0.0)):
                    continue
            else:
                if kind == _K_CUT:
                    if not burning:
                        continue
                    code = O_WPROP
                    g0 = wprop0
                elif kind == _K_IMPACT:  # the ground: hagl falls through 0
                    if trn == TRN_ALTREF:
                        value = f[S_ALTREF]
                    elif trn == TRN_FLAT:
                        value = f[S_TRNLEV]
                    else:
                        code = O_HAGL
                elif kind == _K_ALTMIN:
                    value = f[S_ALTMIN]
                else:
                    value = f[S_ALTMAX]
                if kind != _K_CUT:
                    g0 = (hagl0 if code == O_HAGL else alt0) - value
                g1 = o_end[code] - value
                if kind == _K_ALTMAX:
                    if not (g0 < 0.0 and g1 >= 0.0):
                        continue
                elif kind == _K_IMPACT:
                    if not (g0 > -1e-6 and g1 < 0.0 and g1 < g0):
                        continue
                elif not (g0 > 0.0 and g1 <= 0.0):
                    continue
            if kind == _K_IMPACT and g0 <= 0.0:
                hc = 0.0
            else:
                hc = crossing(code, value, t, y, h, g0, g1, k1, f, ti, pool, t_ev, evn, o, w,
                              method)  # fmt: skip
            if hc < best_h - 1e-12:
                best_h = hc
                best_kind = kind

        nsteps += 1
        if best_kind < 0:
            # accept the step: swap buffers rather than copy them
            for i in range(NY):
                y[i] = ynew[i]
                k1[i] = k1new[i]
            for i in range(NOUT):
                o[i] = o_end[i]
            t = t_end
            k1_ok = True
            measure(ext, t, f, ti, o)
            if pinc > 0.0 and t >= t_print - 1e-9:
                if record:
                    derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_FULL, o, k1)
                    rec, nrec = push(rec, nrec, o)
                kp += 1
                t_print = t_start + kp * pinc
            continue

        # land on the crossing
        if best_h > 0.0:
            advance(method, t, y, best_h, k1, f, ti, pool, t_ev, evn, o, w, ynew)
            ncalls += 1
            for i in range(NY):
                y[i] = ynew[i]
            t = t + best_h
        k1_ok = False
        if best_kind == _K_CUT:
            f[S_CUTOFF] = 1.0
            y[Y_WPROP] = max(y[Y_WPROP], 0.0)
            misc[3] = t
            derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_FULL, o, k1)
            measure(ext, t, f, ti, o)
            rec, nrec = push(rec, nrec, o)
        elif best_kind == _K_IMPACT:
            status = ST_IMPACT
        elif best_kind == _K_ALTMIN:
            status = ST_ALTMIN
        elif best_kind == _K_ALTMAX:
            status = ST_ALTMAX
        elif best_kind == _K_SEC:
            forced = sec
        else:
            forced = next_p

    # --- final state
    derivs(t, y, f, ti, pool, t_ev, evn, LEVEL_FULL, o, k1)
    measure(ext, t, f, ti, o)
    for i in range(NOUT):
        final[i] = o[i]
    if status != ST_OK:
        rec, nrec = push(rec, nrec, o)
    misc[0] = status
    misc[1] = nsteps
    misc[2] = ncalls
    misc[4] = f[S_LONREF]
    misc[5] = f[S_LATREF]
    misc[6] = f[S_ALTREF]
    misc[7] = f[S_RE]
    misc[8] = f[S_RP]
    misc[9] = ncycles
    misc[10] = gticks  # counter ticks: run_kernel turns them into seconds
    finish_extrema(ext, misc, _X0)
    return rec, nrec


@njit(**loop_options)
def fly_many(
    ev_kind, ev_crit, ev_vcol, ev_final, ev_number, ev_reset,
    asg_ptr, asg_slot, asg_op, asg_vcol, tas_ptr, tas_role, tas_tid, hdr, pool, s0,
    values, record, ev_state, ev_time, ev_row, final, misc, gm,
):  # fmt: skip
    """Fly every row of ``values``; returns ``(records, offsets)``: trajectory ``i``'s
    records are ``records[offsets[i]:offsets[i + 1]]``."""
    n = values.shape[0]
    flat = np.empty((1024, NOUT))
    total = 0
    offsets = np.zeros(n + 1, np.int64)
    for i in range(n):
        rec, nrec = fly_one(
            ev_kind, ev_crit, ev_vcol, ev_final, ev_number, ev_reset,
            asg_ptr, asg_slot, asg_op, asg_vcol, tas_ptr, tas_role, tas_tid, hdr, pool, s0,
            values[i], record, ev_state[i], ev_time[i], ev_row[i], final[i], misc[i], gm[i],
        )  # fmt: skip
        if total + nrec > flat.shape[0]:
            cap = flat.shape[0]
            while total + nrec > cap:
                cap *= 2
            bigger = np.empty((cap, NOUT))
            bigger[:total] = flat[:total]
            flat = bigger
        flat[total : total + nrec] = rec[:nrec]
        total += nrec
        offsets[i + 1] = total
    return flat[:total].copy(), offsets
