"""Equations of motion of the 3-DOF point mass, and every output variable.

:func:`derivs` is the one function that evaluates the vehicle and its environment at a
state: it fills the output vector ``o`` (see :data:`.layout.OUTPUT_NAMES`) and the state
derivative ``dy``. Conventions are in :mod:`.frames`; slot names in :mod:`.layout`.

Models (per evaluation, in this order):

1. geodetic position and NED basis; planet-relative velocity components;
2. steering: ``alpha``, ``beta``, ``bnkang`` and throttle ``eta`` from their polynomials
   (:func:`channel`);
3. atmosphere (tables, NASA Glenn, exponential or none) times the density multiplier
   ``denkt * denkm``; winds ``vwut * vwum`` (north) and ``vwvt * vwvm`` (east);
4. aerodynamics on the air-relative velocity: drag ``q sref cd`` along ``-x_w``, lift
   ``q sref cl`` along the banked lift direction, parachute drag
   ``q cdp1t drgpk pi diamp^2 / 4`` along ``-x_w`` while ``npc(32)`` is non-zero;
5. engine 1 while ``iengmf(1) = 1`` and propellant remains: vacuum thrust
   ``eta * tvc1t`` (negative clipped to 0), delivered thrust ``eta tvc1t - ae1t p``
   (clipped at 0) along the gimbal direction; weight flow ``eta tvc1t / ispv`` (N/s, the
   seed's ``iwdf = 2``), so the mass flow is ``eta tvc1t / (ispv go)``; drawn from
   ``wprop`` when ``iwpf(1) = 1``;
6. gravity (point mass for ``npc(16) = 1``, else zonal J2..J8) and the Coriolis and
   centrifugal terms of the rotating planet-fixed frame;
7. parachute inflation while ``parif(1) > 0``:
   ``d(diamp1)/dt = V_e / parif(1)``, ``V_e = |v_air| sqrt(rho / parrho)`` the equivalent
   airspeed (``parrho`` defaults to Mars' mean surface density, 0.01319 kg/m^3). The
   canopy grows one metre in diameter per ``parif`` metres of equivalent air distance: a
   constant filling distance as in the classical fill-constant model ``t_fill = n D / V``,
   with the canopy's opening speed scaling with the square root of the dynamic pressure.
   With the seed's ``parif = 70`` the MPL deck's 13 m chute opens in about 3 s from its
   500 m/s, 13 km handoff.
"""

from __future__ import annotations

import math

import numpy as np

from mplcli._jit import hot, inline, inlined
from mplcli.engine.frames import (
    body_to_ned,
    geodetic_trig,
    geodetic_trig_k,
    ned_basis,
    ned_from_trig,
    spheroid_constants,
)
from mplcli.engine.ground import ground_height
from mplcli.engine.layout import (
    ATM_EXPONENTIAL,
    ATM_GLENN,
    ATM_TABLES,
    CH_ALPHA,
    CH_BANK,
    CH_BETA,
    CH_ETA,
    CH_PITCH,
    CH_ROLL,
    CH_YAW,
    F_CHC,
    F_FRAME,
    F_G,
    F_GEO,
    F_JN,
    F_SEG,
    F_TDIR,
    F_TV,
    G_AERO,
    G_ATM,
    G_WIND,
    H_NDIM,
    H_NX,
    H_NY,
    H_VOFF,
    H_XOFF,
    H_XVAR,
    H_YOFF,
    H_YVAR,
    LEVEL_FULL,
    NCH,
    NH,
    NROLE,
    O_ALPHA,
    O_ATEM,
    O_AZVELR,
    O_BETA,
    O_BNKANG,
    O_CD,
    O_CDP1,
    O_CL,
    O_CROSSRANGE,
    O_DIAMP1,
    O_DOWNRANGE,
    O_ETA,
    O_EVENT,
    O_GAMMAR,
    O_GDALT,
    O_GDLAT,
    O_HAGL,
    O_LONG,
    O_MACH,
    O_PRES,
    O_Q,
    O_RHO,
    O_TDURP,
    O_THRUST,
    O_TIME,
    O_UR,
    O_UW,
    O_VELR,
    O_VR,
    O_VW,
    O_VXI,
    O_WEIGHT,
    O_WPROP,
    O_WR,
    O_XI,
    R_AE1T,
    R_ATEMT,
    R_CDP1T,
    R_CDT,
    R_CLT,
    R_DENKT,
    R_PI1T,
    R_PREST,
    R_TVC1T,
    R_VWUT,
    R_VWVT,
    R_YI1T,
    ROLE_DEFAULTS,
    ROLE_GROUP,
    S_ALTREF,
    S_ATMOS,
    S_AZVELR,
    S_CDM,
    S_CLM,
    S_CUTOFF,
    S_DENKM,
    S_DRGPK,
    S_GAMMAR,
    S_GASGAM,
    S_GASR,
    S_GDALT,
    S_GDLAT,
    S_GO,
    S_HS,
    S_IENG,
    S_IGUID1,
    S_ISPV,
    S_IWPF,
    S_LATREF,
    S_LONG,
    S_LONREF,
    S_MU,
    S_NEEDANG,
    S_NMAX,
    S_NPC3,
    S_NPC4,
    S_NPC32,
    S_OMEGA,
    S_PARIF,
    S_PARRHO,
    S_RE,
    S_RHO0,
    S_RP,
    S_SREF,
    S_TEM,
    S_TIME,
    S_TRNKIND,
    S_TRNLEV,
    S_VELR,
    S_VWUM,
    S_VWVM,
    S_XI,
    STEER_EULER,
    T_HDR,
    T_NVAR,
    T_SHARE,
    T_VARY,
    T_VLIST,
    TRN_ALTREF,
    TRN_FLAT,
    Y_DIAMP,
    Y_MASS,
    Y_WPROP,
)  # fmt: skip
from mplcli.environment import atmosphere
from mplcli.environment.atmosphere import exponential, glenn
from mplcli.environment.geodesy import cartesian_from_geodetic
from mplcli.environment.gravity import zonal_gravity_at
from mplcli.environment.interp import interp1_pool, interp2_pool, segment

DEG = math.pi / 180.0

# The atmosphere's per-evaluation helpers, inlined into derivs (the same functions: a call
# passing its arguments costs more than their arithmetic).
table_state = inlined(atmosphere.table_state)
sound_speed = inlined(atmosphere.sound_speed)


@hot
def table_value(role: int, ti: np.ndarray, pool: np.ndarray, o: np.ndarray) -> float:
    """Value of the table in force for ``role``, its variables read from the outputs ``o``.

    ``ti[role]`` is the table id (-1: none, giving 1 for ``denkt`` and 0 otherwise); the
    header of table ``k`` is ``ti[T_HDR + NH k : T_HDR + NH (k + 1)]``, offsets into ``pool``.
    """
    tid = ti[role]
    if tid < 0:
        return 1.0 if role == R_DENKT else 0.0
    h = T_HDR + NH * tid
    ndim = ti[h + H_NDIM]
    vo = ti[h + H_VOFF]
    if ndim == 0:
        return pool[vo]
    x = o[ti[h + H_XVAR]]
    if ndim == 1:
        return interp1_pool(x, pool, ti[h + H_XOFF], pool, vo, ti[h + H_NX])
    return interp2_pool(
        x, o[ti[h + H_YVAR]], pool, ti[h + H_XOFF], ti[h + H_NX], pool, ti[h + H_YOFF],
        ti[h + H_NY], pool, vo,
    )  # fmt: skip


@hot
def flat_value(ti: np.ndarray, pool: np.ndarray, h: int) -> tuple[bool, float]:
    """``(True, v)`` if the table with header at ``ti[h]`` always returns ``v``, else False.

    A table with no variable or a single point returns its first value; a table whose
    values are all the same finite ``v`` (not -0.0) returns ``v + 0 * ... = v`` at any finite
    input, bit for bit (it differs only at a non-finite input, where the trajectory has
    already failed).
    """
    ndim = ti[h + H_NDIM]
    vo = ti[h + H_VOFF]
    v = pool[vo]
    if ndim == 0 or (ti[h + H_NX] == 1 and (ndim == 1 or ti[h + H_NY] == 1)):
        return True, v
    count = ti[h + H_NX] * (ti[h + H_NY] if ndim == 2 else 1)
    if not math.isfinite(v) or (v == 0.0 and math.copysign(1.0, v) < 0.0):
        return False, v
    for k in range(1, count):
        if pool[vo + k] != v:
            return False, v
    return True, v


@hot
def same_axis(ti: np.ndarray, pool: np.ndarray, ha: int, hb: int) -> bool:
    """True if two 1-D tables read the same variable at the same breakpoints."""
    if ti[ha + H_NDIM] != 1 or ti[hb + H_NDIM] != 1:
        return False
    n = ti[ha + H_NX]
    if ti[ha + H_XVAR] != ti[hb + H_XVAR] or ti[hb + H_NX] != n:
        return False
    xa = ti[ha + H_XOFF]
    xb = ti[hb + H_XOFF]
    for k in range(n):
        if pool[xa + k] != pool[xb + k]:
            return False
    return True


@hot
def resolve_tables(f: np.ndarray, ti: np.ndarray, pool: np.ndarray) -> None:
    """Sort the tables in force into constant and varying ones (after every event).

    A role with no table, or whose table always returns the same value
    (:func:`flat_value`), gets that value, exactly as :func:`table_value` returns it, in
    ``f[F_TV + role]``; the others are flagged in ``ti[T_VARY + role]`` and listed per
    group for :func:`eval_tables`, which finds the segment once for 1-D tables sharing a
    variable and breakpoints (``ti[T_SHARE + role]``). The thrust direction of constant
    gimbal tables is resolved too.
    """
    for g in range(3):
        ti[T_NVAR + g] = 0
    for role in range(NROLE):
        tid = ti[role]
        vary = 0
        value = ROLE_DEFAULTS[role]
        if tid >= 0:
            flat, v = flat_value(ti, pool, T_HDR + NH * tid)
            if flat:
                value = v
            else:
                vary = 1
        ti[T_VARY + role] = vary
        ti[T_SHARE + role] = -1
        if vary:
            g = ROLE_GROUP[role]
            ti[T_VLIST + NROLE * g + ti[T_NVAR + g]] = role
            ti[T_NVAR + g] += 1
        else:
            f[F_TV + role] = value
    # segment sharing, in evaluation order (groups in order, roles in list order)
    for g in range(3):
        for k in range(ti[T_NVAR + g]):
            role = ti[T_VLIST + NROLE * g + k]
            h = T_HDR + NH * ti[role]
            found = -1
            for g2 in range(g + 1):
                n2 = ti[T_NVAR + g2] if g2 < g else k
                for k2 in range(n2):
                    other = ti[T_VLIST + NROLE * g2 + k2]
                    if (
                        found < 0
                        and ti[T_SHARE + other] < 0
                        and same_axis(ti, pool, h, T_HDR + NH * ti[other])
                    ):
                        found = other
            ti[T_SHARE + role] = found
    if ti[T_VARY + R_PI1T] == 0 and ti[T_VARY + R_YI1T] == 0:
        tx_b, ty_b, tz_b = thrust_direction(f[F_TV + R_PI1T], f[F_TV + R_YI1T])
        f[F_TDIR] = tx_b
        f[F_TDIR + 1] = ty_b
        f[F_TDIR + 2] = tz_b


@hot
def thrust_direction(pitch: float, yaw: float) -> tuple[float, float, float]:
    """Engine 1's thrust direction in body axes from the gimbal angles (degrees)."""
    pg = pitch * DEG
    yg = yaw * DEG
    cyg, syg = (1.0, 0.0) if yg == 0.0 else (math.cos(yg), math.sin(yg))
    return math.cos(pg) * cyg, math.cos(pg) * syg, -math.sin(pg)


@inline
def engine_direction(f: np.ndarray, ti: np.ndarray) -> tuple[float, float, float]:
    """Engine 1's thrust direction in body axes: the gimbal direction resolved once when
    its tables are constant, else from the gimbal angles the tables give now."""
    if ti[T_VARY + R_PI1T] == 0 and ti[T_VARY + R_YI1T] == 0:
        return f[F_TDIR], f[F_TDIR + 1], f[F_TDIR + 2]
    return thrust_direction(f[F_TV + R_PI1T], f[F_TV + R_YI1T])


@inline
def euler_to_ned(
    f: np.ndarray, t: float, bx: float, by: float, bz: float
) -> tuple[float, float, float]:
    """The body-axes vector ``(bx, by, bz)`` in the local NED frame, the body attitude
    given by the relative Euler angles (``yawpc``, ``pitpc``, ``rolpc``) at time ``t``."""
    cy_, sy_ = channel_trig(f, CH_YAW, channel_value(f, CH_YAW, t))
    cp_, sp_ = channel_trig(f, CH_PITCH, channel_value(f, CH_PITCH, t))
    cr_, sr_ = channel_trig(f, CH_ROLL, channel_value(f, CH_ROLL, t))
    return body_to_ned(cy_, sy_, cp_, sp_, cr_, sr_, bx, by, bz)


@inline
def eval_tables(g: int, ti: np.ndarray, pool: np.ndarray, o: np.ndarray, f: np.ndarray) -> None:
    """The varying tables of group ``g`` at the outputs ``o``, into ``f[F_TV + role]``."""
    base = T_VLIST + NROLE * g
    for k in range(ti[T_NVAR + g]):
        role = ti[base + k]
        h = T_HDR + NH * ti[role]
        if ti[h + H_NDIM] != 1:
            f[F_TV + role] = table_value(role, ti, pool, o)
            continue
        # interp1_pool, with the segment of an identical axis reused
        x = o[ti[h + H_XVAR]]
        xo = ti[h + H_XOFF]
        vo = ti[h + H_VOFF]
        share = ti[T_SHARE + role]
        if share >= 0:
            i = int(f[F_SEG + share])
        else:
            i = cached_segment(x, pool, xo, ti[h + H_NX], int(f[F_SEG + role]))
        f[F_SEG + role] = i
        x0 = pool[xo + i]
        dx = pool[xo + i + 1] - x0
        if dx == 0.0:
            f[F_TV + role] = pool[vo + i]
        else:
            f[F_TV + role] = pool[vo + i] + (pool[vo + i + 1] - pool[vo + i]) * (x - x0) / dx


@inline
def cached_segment(x: float, xs: np.ndarray, off: int, n: int, guess: int) -> int:
    """:func:`~mplcli.environment.interp.segment`, trying ``guess`` (the last one) first.

    ``segment`` returns 0 for ``x <= xs[1]``, ``n - 2`` for ``x >= xs[n - 2]`` and otherwise
    the ``i`` with ``xs[i] <= x < xs[i + 1]``; the guess is kept only if it satisfies the same
    conditions, so the answer is the same.
    """
    if 0 < guess < n - 2:
        if x > xs[off + 1] and xs[off + guess] <= x and x < xs[off + guess + 1]:
            return guess
    elif guess == 0:
        if x <= xs[off + 1]:
            return 0
    elif guess == n - 2:
        if x >= xs[off + n - 2] and x > xs[off + 1]:
            return guess
    return segment(x, xs, off, n)


@hot
def resolve_channels(f: np.ndarray) -> None:
    """Mark the steering channels whose command is a constant (after every re-set).

    With ``c2 = c3 = c4 = 0`` the polynomial is ``c1 + tau * (+-0) = c1`` at any finite
    ``tau`` when ``c1 != 0``: the value, its cosine and sine are stored once
    (``F_CHC``). With ``c1 = 0`` the sign of the zero :func:`channel` returns depends on
    ``tau`` and on the signs of the zeros, except when all four are ``+0.0``: every partial
    sum is then ``+0 + (+-0) = +0``, so the value is ``+0.0`` (cosine 1, sine 0, as
    ``math.cos`` and ``math.sin`` give them); other zero polynomials are left to
    :func:`channel`.
    """
    for ch in range(NCH):
        k = F_G + 5 * ch
        c = F_CHC + 4 * ch
        v = f[k]
        rest_zero = f[k + 1] == 0.0 and f[k + 2] == 0.0 and f[k + 3] == 0.0
        nonzero = v != 0.0 and math.isfinite(v)
        if rest_zero and (nonzero or _positive_zeros(v, f[k + 1], f[k + 2], f[k + 3])):
            f[c] = 1.0
            f[c + 1] = v
            f[c + 2] = math.cos(v * DEG)
            f[c + 3] = math.sin(v * DEG)
        else:
            f[c] = 0.0


@hot
def _positive_zeros(a: float, b: float, c: float, d: float) -> bool:
    """True if all four are ``+0.0`` (not ``-0.0``)."""
    return (
        a == 0.0
        and b == 0.0
        and c == 0.0
        and d == 0.0
        and math.copysign(1.0, a) > 0.0
        and math.copysign(1.0, b) > 0.0
        and math.copysign(1.0, c) > 0.0
        and math.copysign(1.0, d) > 0.0
    )


@inline
def channel(f: np.ndarray, ch: int, t: float) -> float:
    """A steering channel's command: ``c1 + c2 tau + c3 tau^2 + c4 tau^3``, ``tau = t - t0``."""
    k = F_G + 5 * ch
    tau = t - f[k + 4]
    return f[k] + tau * (f[k + 1] + tau * (f[k + 2] + tau * f[k + 3]))


@inline
def channel_value(f: np.ndarray, ch: int, t: float) -> float:
    """A steering channel's command at ``t``: the stored constant, else :func:`channel`."""
    c = F_CHC + 4 * ch
    return f[c + 1] if f[c] != 0.0 else channel(f, ch, t)


@inline
def channel_trig(f: np.ndarray, ch: int, value: float) -> tuple[float, float]:
    """Cosine and sine of a steering channel's angle ``value`` (degrees, its
    :func:`channel_value`): stored once for a constant channel."""
    c = F_CHC + 4 * ch
    if f[c] != 0.0:
        return f[c + 2], f[c + 3]
    return math.cos(value * DEG), math.sin(value * DEG)


@hot
def initial_state(f: np.ndarray, y: np.ndarray) -> None:
    """Position and velocity (planet-fixed) from the initial-state settings, into ``y``."""
    re = f[S_RE]
    rp = f[S_RP]
    om = f[S_OMEGA]
    th = om * f[S_TIME]
    c = math.cos(th)
    sn = math.sin(th)
    if f[S_NPC4] == 2.0:
        x, yy, z = cartesian_from_geodetic(f[S_GDLAT] * DEG, f[S_LONG] * DEG, f[S_GDALT], re, rp)
    else:
        xi, yi, zi = f[S_XI], f[S_XI + 1], f[S_XI + 2]
        x, yy, z = c * xi + sn * yi, -sn * xi + c * yi, zi
    y[0] = x
    y[1] = yy
    y[2] = z
    if f[S_NPC3] == 4.0:
        sl, cl, so, co, _ = geodetic_trig(x, yy, z, re, rp)
        nx, ny, nz, ex, ey, ez, dx, dy, dz = ned_from_trig(sl, cl, so, co)
        v = f[S_VELR]
        psi = f[S_AZVELR] * DEG
        gam = f[S_GAMMAR] * DEG
        vn = v * math.cos(gam) * math.cos(psi)
        ve = v * math.cos(gam) * math.sin(psi)
        vd = -v * math.sin(gam)
        y[3] = vn * nx + ve * ex + vd * dx
        y[4] = vn * ny + ve * ey + vd * dy
        y[5] = vn * nz + ve * ez + vd * dz
    else:
        vxi, vyi, vzi = f[S_XI + 3], f[S_XI + 4], f[S_XI + 5]
        # planet-relative velocity: rotate, then remove the frame's velocity omega x r
        y[3] = c * vxi + sn * vyi + om * yy
        y[4] = -sn * vxi + c * vyi - om * x
        y[5] = vzi


@hot
def planet_constants(f: np.ndarray) -> None:
    """Store the spheroid's constants of the geodetic conversion in ``f[F_GEO:]`` (after
    the first event, which sets the planet)."""
    e2, ep2_rp, e2_re = spheroid_constants(f[S_RE], f[S_RP])
    f[F_GEO] = e2
    f[F_GEO + 1] = ep2_rp
    f[F_GEO + 2] = e2_re


@hot
def range_frame(f: np.ndarray, o: np.ndarray) -> None:
    """Set up the down/cross-range frame in ``f`` from the initial outputs ``o`` (see frames)."""
    lat = o[O_GDLAT] * DEG
    lon = o[O_LONG] * DEG
    psi = o[O_AZVELR] * DEG
    nx, ny, nz, ex, ey, ez, _, _, _ = ned_basis(lat, lon)
    p0 = (math.cos(lat) * math.cos(lon), math.cos(lat) * math.sin(lon), math.sin(lat))
    e0 = (
        math.cos(psi) * nx + math.sin(psi) * ex,
        math.cos(psi) * ny + math.sin(psi) * ey,
        math.cos(psi) * nz + math.sin(psi) * ez,
    )
    # right-hand normal: e0 x p0
    nr = (
        e0[1] * p0[2] - e0[2] * p0[1],
        e0[2] * p0[0] - e0[0] * p0[2],
        e0[0] * p0[1] - e0[1] * p0[0],
    )
    for i in range(3):
        f[F_FRAME + i] = p0[i]
        f[F_FRAME + 3 + i] = e0[i]
        f[F_FRAME + 6 + i] = nr[i]
    f[F_FRAME + 11] = 0.5 * (f[S_RE] + f[S_RP])
    s_t, c_t = track(f[S_LATREF] * DEG, f[S_LONREF] * DEG, f)
    f[F_FRAME + 9] = s_t
    f[F_FRAME + 10] = c_t


@hot
def track(lat: float, lon: float, f: np.ndarray) -> tuple[float, float]:
    """Along- and cross-track coordinates (m) of a point in the range frame stored in ``f``."""
    k = F_FRAME
    u0 = math.cos(lat) * math.cos(lon)
    u1 = math.cos(lat) * math.sin(lon)
    u2 = math.sin(lat)
    along = math.atan2(
        u0 * f[k + 3] + u1 * f[k + 4] + u2 * f[k + 5], u0 * f[k] + u1 * f[k + 1] + u2 * f[k + 2]
    )
    across = u0 * f[k + 6] + u1 * f[k + 7] + u2 * f[k + 8]
    across = max(-1.0, min(1.0, across))
    return f[k + 11] * along, f[k + 11] * math.asin(across)


@hot
def derivs(
    t: float,
    y: np.ndarray,
    f: np.ndarray,
    ti: np.ndarray,
    pool: np.ndarray,
    t_event: float,
    event_number: float,
    level: int,
    o: np.ndarray,
    dy: np.ndarray,
) -> None:
    """Evaluate the outputs ``o`` and the state derivative ``dy`` at ``(t, y)``.

    ``f`` packs the settings in force, the zonal coefficients, the steering laws and the
    range frame (offsets in :mod:`.layout`); ``ti`` the table ids per role and the table
    headers; ``pool`` the table breakpoints and values. ``t_event`` is the time of the last
    event and ``event_number`` its number. ``level`` :data:`.layout.LEVEL_STAGE` skips the
    angle outputs (gdlat, long, azvelr, gammar) unless a table reads them;
    :data:`.layout.LEVEL_OUTPUTS` fills every output except the down/cross range and the
    inertial state, which :data:`.layout.LEVEL_FULL` adds (``hagl``, the height above the
    ground, only from :data:`.layout.LEVEL_OUTPUTS` up, see :mod:`.ground`).
    """
    x = y[0]
    yy = y[1]
    z = y[2]
    vx = y[3]
    vy = y[4]
    vz = y[5]
    m = y[Y_MASS]
    dia = y[Y_DIAMP]
    re = f[S_RE]
    go = f[S_GO]
    # gravity first: it depends on the position alone, so the processor overlaps it with
    # the geodetic conversion and what follows
    gx, gy, gz = zonal_gravity_at(x, yy, z, f[S_MU], re, f, F_JN, int(f[S_NMAX]))
    sl, cl, so, co, h = geodetic_trig_k(x, yy, z, re, f[S_RP], f[F_GEO], f[F_GEO + 1], f[F_GEO + 2])
    nx, ny, nz, ex, ey, ez, dx, dyy, dz = ned_from_trig(sl, cl, so, co)
    ur = vx * nx + vy * ny + vz * nz
    vr = vx * ex + vy * ey + vz * ez
    wr = vx * dx + vy * dyy + vz * dz
    velr = math.sqrt(vx * vx + vy * vy + vz * vz)
    if level > 0 or f[S_NEEDANG] != 0.0:
        az = math.atan2(vr, ur) / DEG
        if az < 0.0:
            az += 360.0
        o[O_GDLAT] = math.atan2(sl, cl) / DEG
        o[O_LONG] = math.atan2(so, co) / DEG
        o[O_AZVELR] = az
        o[O_GAMMAR] = math.atan2(-wr, math.sqrt(ur * ur + vr * vr)) / DEG
        if level > 0:
            # the height above the ground (see .ground); a flat ground needs no call
            kind = f[S_TRNKIND]
            if kind == TRN_ALTREF:
                o[O_HAGL] = h - f[S_ALTREF]
            elif kind == TRN_FLAT:
                o[O_HAGL] = h - f[S_TRNLEV]
            else:
                o[O_HAGL] = h - ground_height(f, pool, o[O_GDLAT], o[O_LONG])
    o[O_TIME] = t
    o[O_TDURP] = t - t_event
    o[O_EVENT] = event_number
    o[O_GDALT] = h
    o[O_VELR] = velr
    o[O_UR] = ur
    o[O_VR] = vr
    o[O_WR] = wr
    o[O_WPROP] = y[Y_WPROP]
    o[O_WEIGHT] = m * go
    o[O_DIAMP1] = dia
    alpha = channel_value(f, CH_ALPHA, t)
    beta = channel_value(f, CH_BETA, t)
    bank = channel_value(f, CH_BANK, t)
    eta = channel_value(f, CH_ETA, t)
    o[O_ALPHA] = alpha
    o[O_BETA] = beta
    o[O_BNKANG] = bank
    o[O_ETA] = eta

    # atmosphere and winds
    r_gas = f[S_GASR]
    mode = f[S_ATMOS]
    if ti[T_NVAR + G_ATM] > 0:
        eval_tables(G_ATM, ti, pool, o, f)
    if mode == ATM_TABLES:
        p, tem, rho = table_state(f[F_TV + R_PREST], f[F_TV + R_ATEMT], 1.0, r_gas)
    elif mode == ATM_GLENN:
        p, tem, rho = glenn(h)
    elif mode == ATM_EXPONENTIAL:
        p, tem, rho = exponential(h, f[S_RHO0], f[S_HS], f[S_TEM], r_gas)
    else:
        p, tem, rho = 0.0, 0.0, 0.0
    rho *= f[F_TV + R_DENKT] * f[S_DENKM]
    a_sound = sound_speed(tem, f[S_GASGAM], r_gas)
    o[O_RHO] = rho
    o[O_PRES] = p
    o[O_ATEM] = tem
    if ti[T_NVAR + G_WIND] > 0:
        eval_tables(G_WIND, ti, pool, o, f)
    uw = f[F_TV + R_VWUT] * f[S_VWUM]
    vw = f[F_TV + R_VWVT] * f[S_VWVM]
    o[O_UW] = uw
    o[O_VW] = vw
    wx = vx - uw * nx - vw * ex
    wy = vy - uw * ny - vw * ey
    wz = vz - uw * nz - vw * ez
    vair = math.sqrt(wx * wx + wy * wy + wz * wz)
    q = 0.5 * rho * vair * vair
    o[O_Q] = q
    o[O_MACH] = vair / a_sound if a_sound > 0.0 else 0.0

    # wind axes: x_w along v_air, z_0 the wings-level "down" perpendicular to it
    if vair > 1e-9:
        xw0, xw1, xw2 = wx / vair, wy / vair, wz / vair
    else:
        xw0, xw1, xw2 = dx, dyy, dz
    d = dx * xw0 + dyy * xw1 + dz * xw2
    z00, z01, z02 = dx - d * xw0, dyy - d * xw1, dz - d * xw2
    n0 = math.sqrt(z00 * z00 + z01 * z01 + z02 * z02)
    if n0 < 1e-9:
        d = nx * xw0 + ny * xw1 + nz * xw2
        z00, z01, z02 = nx - d * xw0, ny - d * xw1, nz - d * xw2
        n0 = math.sqrt(z00 * z00 + z01 * z01 + z02 * z02)
        if n0 < 1e-9:
            d = ex * xw0 + ey * xw1 + ez * xw2
            z00, z01, z02 = ex - d * xw0, ey - d * xw1, ez - d * xw2
            n0 = math.sqrt(z00 * z00 + z01 * z01 + z02 * z02)
    z00 /= n0
    z01 /= n0
    z02 /= n0
    # y_0 = z_0 x x_w (right of the flight direction)
    y00 = z01 * xw2 - z02 * xw1
    y01 = z02 * xw0 - z00 * xw2
    y02 = z00 * xw1 - z01 * xw0
    cs, ss = channel_trig(f, CH_BANK, bank)
    zw0, zw1, zw2 = cs * z00 - ss * y00, cs * z01 - ss * y01, cs * z02 - ss * y02

    if ti[T_NVAR + G_AERO] > 0:
        eval_tables(G_AERO, ti, pool, o, f)
    c_drag = f[F_TV + R_CDT] * f[S_CDM]
    c_lift = f[F_TV + R_CLT] * f[S_CLM]
    cdp = f[F_TV + R_CDP1T] * f[S_DRGPK]
    o[O_CD] = c_drag
    o[O_CL] = c_lift
    o[O_CDP1] = cdp
    sref = f[S_SREF]
    drag = q * sref * c_drag
    if f[S_NPC32] != 0.0:
        drag += q * cdp * 0.25 * math.pi * dia * dia
    lift = q * sref * c_lift
    fx = -drag * xw0 - lift * zw0
    fy = -drag * xw1 - lift * zw1
    fz = -drag * xw2 - lift * zw2

    # engine 1
    thrust = 0.0
    wdot = 0.0
    if f[S_IENG] == 1.0 and f[S_CUTOFF] == 0.0:
        tvac = eta * f[F_TV + R_TVC1T]
        if tvac < 0.0:
            tvac = 0.0
        thrust = tvac - f[F_TV + R_AE1T] * p
        if thrust < 0.0:
            thrust = 0.0
        if thrust > 0.0:
            tx_b, ty_b, tz_b = engine_direction(f, ti)
            if f[S_IGUID1] == STEER_EULER:
                tn, te, td = euler_to_ned(f, t, tx_b, ty_b, tz_b)
                fx += thrust * (tn * nx + te * ex + td * dx)
                fy += thrust * (tn * ny + te * ey + td * dyy)
                fz += thrust * (tn * nz + te * ez + td * dz)
            else:
                yw0, yw1, yw2 = cs * y00 + ss * z00, cs * y01 + ss * z01, cs * y02 + ss * z02
                ca, sa = channel_trig(f, CH_ALPHA, alpha)
                cb, sb = (1.0, 0.0) if beta == 0.0 else channel_trig(f, CH_BETA, beta)
                # the thrust direction's components along the banked wind axes
                cx = tx_b * ca * cb + ty_b * sb + tz_b * sa * cb
                cy = -tx_b * ca * sb + ty_b * cb - tz_b * sa * sb
                cz = -tx_b * sa + tz_b * ca
                fx += thrust * (cx * xw0 + cy * yw0 + cz * zw0)
                fy += thrust * (cx * xw1 + cy * yw1 + cz * zw1)
                fz += thrust * (cx * xw2 + cy * yw2 + cz * zw2)
        isp = f[S_ISPV]
        if isp > 0.0:
            wdot = tvac / isp
    o[O_THRUST] = thrust

    # gravity and the rotating frame
    om = f[S_OMEGA]
    dy[0] = vx
    dy[1] = vy
    dy[2] = vz
    dy[3] = fx / m + gx + 2.0 * om * vy + om * om * x
    dy[4] = fy / m + gy - 2.0 * om * vx + om * om * yy
    dy[5] = fz / m + gz
    dy[Y_MASS] = -wdot / go
    dy[Y_WPROP] = -wdot if f[S_IWPF] == 1.0 else 0.0
    parif = f[S_PARIF]
    if parif > 0.0 and rho > 0.0:
        # equivalent airspeed V sqrt(rho / rho_ref) per parif metres
        dy[Y_DIAMP] = vair * math.sqrt(rho / f[S_PARRHO]) / parif
    else:
        dy[Y_DIAMP] = 0.0

    if level == LEVEL_FULL:
        s_v, c_v = track(math.atan2(sl, cl), math.atan2(so, co), f)
        o[O_DOWNRANGE] = f[F_FRAME + 9] - s_v
        o[O_CROSSRANGE] = f[F_FRAME + 10] - c_v
        th = om * t
        c = math.cos(th)
        sn = math.sin(th)
        o[O_XI] = c * x - sn * yy
        o[O_XI + 1] = sn * x + c * yy
        o[O_XI + 2] = z
        ivx = vx - om * yy
        ivy = vy + om * x
        o[O_VXI] = c * ivx - sn * ivy
        o[O_VXI + 1] = sn * ivx + c * ivy
        o[O_VXI + 2] = vz
