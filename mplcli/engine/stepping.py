"""Step-level helpers of the flight loop: one RK4 step, criteria, crossings, event inputs,
one closed-loop guidance cycle with its navigation noise, and the per-step extrema of the
quantities a mission limits (:data:`EXTREMA_NAMES`).

All are numba-compiled and allocation-free except :func:`push` (which grows the record
buffer); :mod:`.integrator` strings them into the flight loop.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from mplcli._jit import hot, loop_options
from mplcli.engine.clock import cycle_count
from mplcli.engine.dynamics import (
    channel_trig,
    derivs,
    engine_direction,
    euler_to_ned,
    resolve_channels,
)
from mplcli.engine.frames import geodetic_trig, ned_from_trig
from mplcli.engine.guidance import C_BANK, C_ETA, C_PITCH, C_ROLL, C_YAW, NCMD, NPAR, guide
from mplcli.engine.layout import (
    CH_ALPHA,
    CH_BANK,
    CH_BETA,
    CH_ETA,
    CH_PITCH,
    CH_ROLL,
    CH_YAW,
    CHANNEL_SLOTS,
    F_G,
    LEVEL_FULL,
    LEVEL_OUTPUTS,
    LEVEL_STAGE,
    NCH,
    NOUT,
    NPAR_G,
    NY,
    O_ALPHA,
    O_AZVELR,
    O_BETA,
    O_BNKANG,
    O_CL,
    O_CROSSRANGE,
    O_DOWNRANGE,
    O_ETA,
    O_GAMMAR,
    O_GDALT,
    O_GDLAT,
    O_HAGL,
    O_LONG,
    O_Q,
    O_TDURP,
    O_THRUST,
    O_TIME,
    O_UR,
    O_UW,
    O_VR,
    O_VW,
    O_VXI,
    O_WPROP,
    O_WR,
    O_XI,
    OP_SET_DIAMP,
    OP_SET_WEIGHT,
    OP_SET_WPROP,
    OP_SUB_WEIGHT,
    S_ALTREF,
    S_CUTOFF,
    S_GO,
    S_GPAR,
    S_GUIDM,
    S_IGUID1,
    S_NAVB,
    S_NAVR,
    S_NAVS,
    S_NAVSD,
    S_RE,
    S_RP,
    S_TRNKIND,
    S_TRNLEV,
    STEER_EULER,
    TRN_ALTREF,
    TRN_FLAT,
    Y_DIAMP,
    Y_MASS,
    Y_WPROP,
)


@hot
def is_time(code: int) -> bool:
    return code == O_TIME or code == O_TDURP


@hot
def level_of(code: int) -> int:
    """The derivative level at which output ``code`` is computed."""
    if code == O_DOWNRANGE or code == O_CROSSRANGE or (O_XI <= code <= O_VXI + 2):
        return LEVEL_FULL
    if code == O_GDLAT or code == O_LONG or code == O_AZVELR or code == O_GAMMAR:
        return LEVEL_OUTPUTS
    if code == O_HAGL:  # the ground is found at the vehicle's gdlat and long
        return LEVEL_OUTPUTS
    return LEVEL_STAGE


@hot
def rk4(t, y, h, k1, f, ti, pool, t_ev, evn, o, w, yout):
    """One RK4 step of length ``h`` from ``(t, y)`` given ``k1 = f(t, y)``, into ``yout``."""
    k2 = w[1]
    k3 = w[2]
    k4 = w[3]
    yt = w[4]
    for i in range(NY):
        yt[i] = y[i] + 0.5 * h * k1[i]
    derivs(t + 0.5 * h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k2)
    for i in range(NY):
        yt[i] = y[i] + 0.5 * h * k2[i]
    derivs(t + 0.5 * h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k3)
    for i in range(NY):
        yt[i] = y[i] + h * k3[i]
    derivs(t + h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k4)
    for i in range(NY):
        yout[i] = y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


# Dormand-Prince 5(4): nodes, coefficients, 5th-order weights and the error weights
# (5th minus embedded 4th order); the 7th stage is the derivative at the step's end (FSAL).
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                                -5103.0 / 18656.0)  # fmt: skip
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0,
                                -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)  # fmt: skip
#: Integration methods (``npc(2)``): fixed-step RK4 at ``dt``; Dormand-Prince 5(4) with
#: error control.
METHOD_RK4, METHOD_DP54 = 1, 2


@hot
def dp5(t, y, h, k1, f, ti, pool, t_ev, evn, o, w, yout):
    """One Dormand-Prince step of length ``h`` (5th order) from ``(t, y)``, ``k1 = f(t, y)``.

    Stages 2..6 are left in ``w[8:13]`` for :func:`dp_error`.
    """
    k2 = w[8]
    k3 = w[9]
    k4 = w[10]
    k5 = w[11]
    k6 = w[12]
    yt = w[4]
    for i in range(NY):
        yt[i] = y[i] + h * (_A21 * k1[i])
    derivs(t + 0.2 * h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k2)
    for i in range(NY):
        yt[i] = y[i] + h * (_A31 * k1[i] + _A32 * k2[i])
    derivs(t + 0.3 * h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k3)
    for i in range(NY):
        yt[i] = y[i] + h * (_A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i])
    derivs(t + 0.8 * h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k4)
    for i in range(NY):
        yt[i] = y[i] + h * (_A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
    derivs(t + (8.0 / 9.0) * h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k5)
    for i in range(NY):
        yt[i] = y[i] + h * (_A61 * k1[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i]
                            + _A65 * k5[i])  # fmt: skip
    derivs(t + h, yt, f, ti, pool, t_ev, evn, LEVEL_STAGE, o, k6)
    for i in range(NY):
        yout[i] = y[i] + h * (_B1 * k1[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i]
                              + _B6 * k6[i])  # fmt: skip


@hot
def dp_error(y, yout, h, k1, k7, w, rtol):
    """The largest ratio of the step's error estimate to ``rtol (1 + max(|y|, |yout|))``
    over the components (after :func:`dp5`, ``k7 = f(t + h, yout)``); 1 is the tolerance."""
    worst = 0.0
    for i in range(NY):
        e = h * (_E1 * k1[i] + _E3 * w[9, i] + _E4 * w[10, i] + _E5 * w[11, i]
                 + _E6 * w[12, i] + _E7 * k7[i])  # fmt: skip
        sc = rtol * (1.0 + max(abs(y[i]), abs(yout[i])))
        worst = max(worst, abs(e) / sc)
    return worst


@hot
def advance(method, t, y, h, k1, f, ti, pool, t_ev, evn, o, w, yout):
    """One step of the deck's method (:data:`METHOD_RK4` or :data:`METHOD_DP54`)."""
    if method == METHOD_DP54:
        dp5(t, y, h, k1, f, ti, pool, t_ev, evn, o, w, yout)
    else:
        rk4(t, y, h, k1, f, ti, pool, t_ev, evn, o, w, yout)


@hot
def criterion(code, t, y, f, ti, pool, t_ev, evn, o, scratch):
    """Output ``code`` at ``(t, y)`` (fills ``o``)."""
    level = max(level_of(code), LEVEL_OUTPUTS)
    derivs(t, y, f, ti, pool, t_ev, evn, level, o, scratch)
    return o[code]


@hot
def crossing(code, value, t, y, h, g0, g1, k1, f, ti, pool, t_ev, evn, o, w, method):
    """Step length in ``(0, h]`` at which output ``code`` crosses ``value`` (Illinois)."""
    a = 0.0
    fa = g0
    b = h
    fb = g1
    ftol = 1e-12 * max(1.0, abs(value))
    ytrial = w[6]
    c = b
    for _ in range(100):
        if fb == fa:
            c = b
            break
        c = b - fb * (b - a) / (fb - fa)
        if c <= min(a, b) or c >= max(a, b):
            c = 0.5 * (a + b)
        advance(method, t, y, c, k1, f, ti, pool, t_ev, evn, o, w, ytrial)
        fc = criterion(code, t + c, ytrial, f, ti, pool, t_ev, evn, o, w[7]) - value
        if abs(fc) <= ftol:
            break
        if (fc > 0.0) == (fb > 0.0):
            fa *= 0.5
        else:
            a = b
            fa = fb
        b = c
        fb = fc
        if abs(b - a) < 1e-10:
            break
    return c


@njit(**loop_options)
def push(rec, nrec, o):
    if nrec == rec.shape[0]:
        bigger = np.empty((2 * rec.shape[0], NOUT))
        bigger[:nrec] = rec[:nrec]
        rec = bigger
    rec[nrec, :] = o
    return rec, nrec + 1


@hot
def apply_event(e, values, asg_ptr, asg_slot, asg_op, asg_vcol, tas_ptr, tas_role, tas_tid,
           f, ti, y, started):  # fmt: skip
    """Apply event ``e``'s assignments and tables to the settings (and the state if started)."""
    for k in range(asg_ptr[e], asg_ptr[e + 1]):
        v = values[asg_vcol[k]]
        f[asg_slot[k]] = v
        if started:
            op = asg_op[k]
            if op == OP_SET_WEIGHT:
                y[Y_MASS] = v / f[S_GO]
            elif op == OP_SUB_WEIGHT:
                y[Y_MASS] -= v / f[S_GO]
            elif op == OP_SET_WPROP:
                y[Y_WPROP] = v
                if v > 0.0:
                    f[S_CUTOFF] = 0.0
            elif op == OP_SET_DIAMP:
                y[Y_DIAMP] = v
    for k in range(tas_ptr[e], tas_ptr[e + 1]):
        ti[tas_role[k]] = tas_tid[k]


@hot
def next_primary(kind, after):
    for e in range(after + 1, kind.shape[0]):
        if kind[e] == 0:
            return e
    return -1


@hot
def secondary_after(kind, after, next_p):
    e = after + 1
    if e < kind.shape[0] and kind[e] == 1 and (next_p < 0 or e < next_p):
        return e
    return -1


@hot
def reset_channels(f, ev_reset, e, t):
    for ch in range(NCH):
        if e == 0 or ev_reset[e, ch] == 1:
            for j in range(4):
                f[F_G + 5 * ch + j] = f[CHANNEL_SLOTS[ch] + j]
            f[F_G + 5 * ch + 4] = t
    resolve_channels(f)


if NPAR != NPAR_G:  # pragma: no cover - a guard on the two modules' constants
    raise ImportError(f"guidance.NPAR = {NPAR} but layout.NPAR_G = {NPAR_G}")

#: The steering channel each guidance command sets, indexed by command
#: (:data:`.guidance.C_BANK` ... :data:`.guidance.C_ROLL`).
COMMAND_CHANNELS = (CH_BANK, CH_ETA, CH_YAW, CH_PITCH, CH_ROLL)
if (C_BANK, C_ETA, C_YAW, C_PITCH, C_ROLL) != tuple(range(NCMD)):  # pragma: no cover
    raise ImportError("the guidance commands are not numbered 0 .. NCMD - 1 in this order")

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@hot
def splitmix64(x: np.uint64) -> np.uint64:
    """The splitmix64 finalizer of ``x + golden``: a bijective 64-bit hash."""
    z = x + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@hot
def unit_uniform(seed: int, k: int, j: int) -> float:
    """A uniform number in (0, 1), a pure function of ``(seed, k, j)``: 53 bits of
    ``splitmix64(splitmix64(splitmix64(seed) + k) + j)`` (counter-based, no state)."""
    h = splitmix64(np.uint64(seed))
    h = splitmix64(h + np.uint64(k))
    h = splitmix64(h + np.uint64(j))
    return (float(h >> np.uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@hot
def unit_normal(seed: int, k: int, j: int) -> float:
    """A standard normal number, a pure function of ``(seed, k, j)`` (Box-Muller on the
    uniforms of streams ``2 j`` and ``2 j + 1``): draw ``j`` of cycle ``k``."""
    u1 = unit_uniform(seed, k, 2 * j)
    u2 = unit_uniform(seed, k, 2 * j + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


@hot
def navigated(y, f, k, nav):
    """The state the guidance sees at cycle ``k``: ``y[0:6]`` plus the navigation error
    (bias ``navb`` plus ``navs`` times draw ``k`` of the noise, north-east-down at the
    true position; the down position's also ``navr(1)`` plus ``navr(2)`` times draw 6,
    times the height above ``altref``) rotated into the planet-fixed frame, into ``nav``."""
    sl, cl, so, co, alt = geodetic_trig(y[0], y[1], y[2], f[S_RE], f[S_RP])
    nx, ny, nz, ex, ey, ez, dx, dy, dz = ned_from_trig(sl, cl, so, co)
    seed = int(f[S_NAVSD])
    for part in range(2):
        en = f[S_NAVB + 3 * part]
        ee = f[S_NAVB + 3 * part + 1]
        ed = f[S_NAVB + 3 * part + 2]
        s_n = f[S_NAVS + 3 * part]
        s_e = f[S_NAVS + 3 * part + 1]
        s_d = f[S_NAVS + 3 * part + 2]
        if s_n != 0.0:
            en += s_n * unit_normal(seed, k, 3 * part)
        if s_e != 0.0:
            ee += s_e * unit_normal(seed, k, 3 * part + 1)
        if s_d != 0.0:
            ed += s_d * unit_normal(seed, k, 3 * part + 2)
        if part == 0 and (f[S_NAVR] != 0.0 or f[S_NAVR + 1] != 0.0):
            h = max(alt - f[S_ALTREF], 0.0)
            ed += f[S_NAVR] * h
            if f[S_NAVR + 1] != 0.0:
                ed += f[S_NAVR + 1] * h * unit_normal(seed, k, 6)
        b = 3 * part
        nav[b] = y[b] + (en * nx + ee * ex + ed * dx)
        nav[b + 1] = y[b + 1] + (en * ny + ee * ey + ed * dy)
        nav[b + 2] = y[b + 2] + (en * nz + ee * ez + ed * dz)


@hot
def guidance_cycle(t, y, f, o, gm, k, nav, cmd, cmd_set):
    """Guidance cycle ``k`` (counted over the flight) at ``t``: the law ``guidm`` sees the
    navigated state; each command it flags becomes its channel's constant from ``t``.

    Returns the cycle counter's ticks spent in the law (:func:`.clock.cycle_count` read
    before and after :func:`.guidance.guide`; no number the flight computes depends on it).
    """
    navigated(y, f, k, nav)
    for c in range(NCMD):
        cmd[c] = 0.0
        cmd_set[c] = 0
    start = cycle_count()
    guide(int(f[S_GUIDM]), t, nav, o, f, f[S_GPAR : S_GPAR + NPAR_G], gm, cmd, cmd_set)
    ticks = cycle_count() - start
    changed = False
    for c in range(NCMD):
        if cmd_set[c] != 0:
            base = F_G + 5 * COMMAND_CHANNELS[c]
            f[base] = cmd[c]
            f[base + 1] = 0.0
            f[base + 2] = 0.0
            f[base + 3] = 0.0
            f[base + 4] = t
            changed = True
    if changed:
        resolve_channels(f)
    return max(ticks, 0)


#: The per-trajectory extrema the flight loop keeps (``misc`` columns, in this order), each
#: measured on every state the loop accepts: every integration step's end, every event
#: (before and after its inputs apply), every record and the stop. "Lifting": the lift
#: coefficient in force is non-zero (the MPL deck's parafoil, events 25 to 250);
#: "thrusting": engine 1 delivers thrust (> 0). NaN where the phase never occurs.
#: ``min_hagl_m`` is the smallest height above the local ground (``hagl``, see
#: :mod:`.ground`): over a flat ground ``gdalt`` less its level, the same subtraction
#: ``hagl`` is; over a grid the loop computes ``hagl`` at every accepted state.
EXTREMA_NAMES = (
    "max_q_pa", "max_bank_lifting_deg", "max_bank_thrusting_deg", "min_eta_thrusting",
    "max_eta_thrusting", "max_tilt_thrusting_deg", "min_gdalt_m", "min_wprop_n", "min_hagl_m",
)  # fmt: skip
NX = len(EXTREMA_NAMES)
(X_MAX_Q, X_MAX_BANK_LIFT, X_MAX_BANK_THRUST, X_MIN_ETA, X_MAX_ETA, X_MAX_TILT, X_MIN_GDALT,
 X_MIN_WPROP, X_MIN_HAGL) = range(NX)  # fmt: skip
_DEG = math.pi / 180.0


@hot
def thrust_tilt(t, f, ti, o):
    """Angle (deg) between engine 1's thrust and the local up at the state ``o`` describes
    (``o`` and the table values in ``f`` just filled by :func:`.dynamics.derivs`).

    The direction :func:`.dynamics.derivs` thrusts along, restated in north-east-down
    components (as :mod:`mplcli.mission.geometry` does): only its down component is needed.
    """
    tx_b, ty_b, tz_b = engine_direction(f, ti)
    if f[S_IGUID1] == STEER_EULER:
        _, _, down = euler_to_ned(f, t, tx_b, ty_b, tz_b)
    else:
        # wind axes in NED: x_w along the air-relative velocity, z_0 the part of down
        # (else of north, else of east) perpendicular to it, y_0 = z_0 x x_w
        wn = o[O_UR] - o[O_UW]
        we = o[O_VR] - o[O_VW]
        wd = o[O_WR]
        vair = math.sqrt(wn * wn + we * we + wd * wd)
        if vair > 1e-9:
            x0, x1, x2 = wn / vair, we / vair, wd / vair
        else:
            x0, x1, x2 = 0.0, 0.0, 1.0
        z0, z1, z2 = -x2 * x0, -x2 * x1, 1.0 - x2 * x2
        n0 = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        if n0 < 1e-9:
            z0, z1, z2 = 1.0 - x0 * x0, -x0 * x1, -x0 * x2
            n0 = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
            if n0 < 1e-9:
                z0, z1, z2 = -x1 * x0, 1.0 - x1 * x1, -x1 * x2
                n0 = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        z0, z1, z2 = z0 / n0, z1 / n0, z2 / n0
        y2 = z0 * x1 - z1 * x0
        cs, ss = channel_trig(f, CH_BANK, o[O_BNKANG])
        ca, sa = channel_trig(f, CH_ALPHA, o[O_ALPHA])
        beta = o[O_BETA]
        cb, sb = (1.0, 0.0) if beta == 0.0 else channel_trig(f, CH_BETA, beta)
        cx = tx_b * ca * cb + ty_b * sb + tz_b * sa * cb
        cy = -tx_b * ca * sb + ty_b * cb - tz_b * sa * sb
        cz = -tx_b * sa + tz_b * ca
        down = cx * x2 + cy * (cs * y2 + ss * z2) + cz * (cs * z2 - ss * y2)
    norm = math.sqrt(tx_b * tx_b + ty_b * ty_b + tz_b * tz_b)
    c = -down / norm if norm > 0.0 else 1.0
    return math.acos(max(-1.0, min(1.0, c))) / _DEG


@hot
def start_extrema(x):
    """Reset the extrema ``x`` (:data:`EXTREMA_NAMES`): nothing measured yet."""
    for i in range(NX):
        x[i] = math.nan


@hot
def _more(x, i, v):
    if v == v and not (x[i] >= v):  # x[i] NaN: not measured yet
        x[i] = v


@hot
def _less(x, i, v):
    if v == v and not (x[i] <= v):
        x[i] = v


@hot
def measure(x, t, f, ti, o):
    """Fold the state ``o`` describes at ``t`` into the extrema ``x``; reads only."""
    _more(x, X_MAX_Q, o[O_Q])
    _less(x, X_MIN_GDALT, o[O_GDALT])
    _less(x, X_MIN_WPROP, o[O_WPROP])
    kind = f[S_TRNKIND]
    if kind == TRN_ALTREF:
        _less(x, X_MIN_HAGL, o[O_GDALT] - f[S_ALTREF])
    elif kind == TRN_FLAT:
        _less(x, X_MIN_HAGL, o[O_GDALT] - f[S_TRNLEV])
    else:  # a grid: hagl is computed at every state the loop accepts
        _less(x, X_MIN_HAGL, o[O_HAGL])
    bank = abs(o[O_BNKANG])
    if o[O_CL] != 0.0:
        _more(x, X_MAX_BANK_LIFT, bank)
    if o[O_THRUST] > 0.0:
        _more(x, X_MAX_BANK_THRUST, bank)
        _less(x, X_MIN_ETA, o[O_ETA])
        _more(x, X_MAX_ETA, o[O_ETA])
        _more(x, X_MAX_TILT, thrust_tilt(t, f, ti, o))


@hot
def finish_extrema(x, misc, first):
    """Write the extrema into ``misc[first:first + NX]`` (NaN: never measured)."""
    for i in range(NX):
        misc[first + i] = x[i]
