"""Closed-loop guidance laws, flown inside the engine loop (deck input ``guidm``).

The flight loop (:mod:`.integrator`) calls :func:`guide` at every guidance time while the
law in force (``guidm``, set by events) is not :data:`LAW_NONE`: at the event that sets
it, then every ``1 / guidhz`` seconds. It passes the *navigated* state (the true state
plus the case's navigation error), the outputs at the true state, the settings in force,
the law's parameters (``gpar(1..NPAR)``) and the trajectory's guidance memory ``gm``
(:data:`NG` floats, zero at the start, kept from cycle to cycle and returned with the
trajectory). The law writes the commands it sets into ``cmd`` and flags them in
``cmd_set``; the loop makes each flagged command its steering channel's constant value
until the next cycle (the others keep the deck's steering).

Contract (the flight loop relies on it):

- :func:`guide` allocates nothing, draws no random numbers, reads no clock: the same
  inputs give the same commands, on any thread;
- it reads from ``o`` only what a vehicle measures of itself (time, tdurp, event, wprop,
  weight, eta, bnkang, thrust): the position and velocity come from ``nav``;
- ``nav`` holds the planet-fixed position (m) and the planet-relative velocity (m/s) in
  the planet-fixed frame of :mod:`.frames` (the state ``y[0:6]`` plus the error).

The laws (``docs/guide/guidance.md``; :mod:`mplcli.mission.guided` builds the decks):

- :data:`LAW_PARAFOIL` (:func:`parafoil_law`): bank commands that loiter until a
  predicted homing glide would use up the height to the jettison, then home on the
  target, to reach the jettison height at an aim range heading at it;
- :data:`LAW_POWERED` (:func:`powered_law`): throttle and thrust direction, ZEM/ZEV to a
  point above the target and a constant-rate vertical segment to touchdown, within the
  tilt and throttle limits.
"""

from __future__ import annotations

import math

import numpy as np

from mplcli._jit import hot
from mplcli.engine.frames import euler_for_thrust, geodetic_trig, ned_from_trig
from mplcli.engine.layout import (
    O_ETA,
    O_THRUST,
    O_WEIGHT,
    O_WPROP,
    S_ALTREF,
    S_GO,
    S_LATREF,
    S_LONREF,
    S_MU,
    S_OMEGA,
    S_RE,
    S_RP,
)

#: Guidance memory slots per trajectory.
NG = 32
#: Law parameters ``gpar(1..NPAR)``.
NPAR = 20
#: Command slots: bank angle (deg), throttle ``eta``, and the relative Euler angles of
#: ``iguid(1) = 2`` steering: yaw, pitch, roll (deg).
C_BANK, C_ETA, C_YAW, C_PITCH, C_ROLL = range(5)
NCMD = 5

#: No guidance: the deck's own steering flies.
LAW_NONE = 0
#: The parafoil predictor-corrector (bank commands).
LAW_PARAFOIL = 1
#: The powered terminal-descent law (throttle and thrust direction).
LAW_POWERED = 2

# --- parafoil law parameters (0-based gpar elements) ---
#: jettison height above altref (m); aim range short of the target at the jettison (m);
#: largest bank (deg); bank per degree of heading error; straight final-approach time (s);
#: the wind the law assumes, north and east (m/s); side-switch hysteresis (deg).
#: the loiter's angle off the line of sight (deg); the lift-to-drag ratio assumed at first;
#: the density at the jettison height (kg/m^3); the canopy's S C_L (m^2); the predicted
#: spare height (m) at which the law commits to homing (the predictor's bias allowance);
#: the bank limit of the final approach (deg).
(
    PF_HJET, PF_AIMBACK, PF_BANKMAX, PF_KHEAD, PF_TFINAL, PF_WN, PF_WE, PF_HYST, PF_LOITER,
    PF_LD, PF_RHO, PF_SCL, PF_SPARE, PF_FINALBANK,
) = range(14)  # fmt: skip
# --- powered law parameters (0-based gpar elements) ---
#: tilt limit from vertical (deg); throttle range; full vacuum thrust planned with (N);
#: gimbal pitch and yaw of engine 1 (deg); height (m) and rate (m/s) of the final vertical
#: segment; share of full thrust the time-to-go is planned for; nozzle pressure loss (N);
#: horizontal position (1/s^2) and velocity (1/s) gains, vertical rate gain (1/s) of the
#: final segment; the coast's look-ahead (s; 0: no coast, the plan starts at once); the
#: aim point's offset from the target, north, east (m) and up (m): a divert, such as a
#: hazard-avoidance retarget (0: the target itself).
(
    PW_TILT, PW_ETAMIN, PW_ETAMAX, PW_THRUST, PW_PI1T, PW_YI1T, PW_HF, PW_VF, PW_MARGIN,
    PW_LOSS, PW_KP, PW_KD, PW_KV, PW_COAST, PW_AIMN, PW_AIME, PW_AIMH,
) = range(17)  # fmt: skip

# --- guidance memory (gm) slots ---
#: parafoil: cycles flown, side of the spiral (+1 right, -1 left), last bank (deg), last
#: time to the jettison (s), last range (m), last heading angle off the line of sight
#: (deg), committed to homing (1), lift-to-drag estimate, predicted spare height (m)
#: and the airspeed calibration (measured over modelled)
(
    G_PF_N, G_PF_SIDE, G_PF_BANK, G_PF_TGO, G_PF_RANGE, G_PF_PHI, G_PF_MODE, G_PF_LD,
    G_PF_SPARE, G_PF_CAL,
) = range(10)  # fmt: skip
#: powered: cycles flown, time-to-go (s), phase (0 ZEM/ZEV, 1 final vertical), thrust
#: estimate (N), largest tilt (deg), largest throttle, smallest throttle, last time (s),
#: time the final segment began (s), the time-to-go searches run, the cycles braking at
#: full thrust with no plan, the smoothed position (3 slots), lit (1) after the coast
(
    G_PW_N, G_PW_TGO, G_PW_PHASE, G_PW_TVAC, G_PW_TILTMAX, G_PW_ETAMAX, G_PW_ETAMIN,
    G_PW_T, G_PW_TFINAL, G_PW_SEARCHES, G_PW_BRAKES, G_PW_POS, G_PW_POS1, G_PW_POS2, G_PW_LIT,
) = range(16, 31)  # fmt: skip
#: (G_PW_POS .. G_PW_POS + 2: the smoothed planet-fixed position)
#: powered: the weight at the last cycle (N) and the measured propellant flow per unit
#: throttle (N/s)
G_PW_WLAST, G_PW_FLOW = 31, 15

DEG = math.pi / 180.0
#: Parafoil predictor: step (s), most steps, density scale height (m), and the share of
#: each new lift-to-drag measurement taken into the estimate.
PREDICT_STEP_S = 1.0
PREDICT_STEPS = 400
SCALE_HEIGHT_M = 11900.0
LD_FILTER = 0.02
#: The lift-to-drag ratio is measured only with the bank under this (deg): in turns the
#: glide is not steady.
LD_BANK_DEG = 5.0
#: Parafoil: the share of the height left to the jettison added to the commit margin (an
#: allowance for a lift-to-drag ratio or density off the assumed ones: a surplus can be
#: burnt after the commit, a deficit cannot be made up).
COMMIT_SHARE = 0.15
#: Final segment: the horizontal approach speed the PD law commands near the target
#: (m/s); farther off it may go up to :data:`FINAL_TRANSIT_MPS`, as fast as it can brake
#: at :data:`FINAL_BRAKE_MPS2` within :data:`FINAL_OFFSET_M` of the target (a long
#: transit at a crawl hovers the propellant away).
FINAL_VMAX_MPS = 3.0
FINAL_TRANSIT_MPS = 10.0
FINAL_BRAKE_MPS2 = 1.0
#: Final segment: the height (m) allowed beyond the navigated one when the propellant left
#: is budgeted (for the down-navigation bias), and the share of the propellant's hover time
#: (propellant left over the measured flow) budgeted.
FUEL_HEIGHT_M = 0.0
FUEL_SHARE = 0.97
#: Final segment: once the propellant budget needs this share of the final rate, or the
#: transit to the target and the descent left after it would outlast the budgeted
#: propellant, the horizontal chase stops (the touchdown is then vertical, wherever it is).
FUEL_STOP_SHARE = 0.8
#: Powered law: the share of each position fix taken into the smoothed position per cycle
#: (the velocity, a hundred times less noisy, carries it between fixes).
NAV_GAIN = 0.05
#: Coast: ignite when the height left is under this many constant-deceleration stops.
COAST_MARGIN = 1.15
#: Points checked for a dip below the aim point along a vertical profile.
DIP_SAMPLES = 12
#: Final segment: the horizontal offset (m) and speed (m/s) that halve the descent rate.
FINAL_OFFSET_M = 5.0
FINAL_SPEED_MPS = 0.5
#: Final segment: the share of the final rate kept however large the offset (it always
#: descends, so an offset it cannot null cannot hold it up until the propellant is gone).
FINAL_MIN_SHARE = 0.3
#: Final segment: a fast transit descends at the final rate down to this navigated height
#: (m) and holds there (the radar's down error is a fraction of the height: small here).
TRANSIT_HOLD_M = 8.0


@hot
def _relative_from(
    x: float, y: float, z: float, vx: float, vy: float, vz: float, f: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """:func:`target_relative` of a planet-fixed position and velocity."""
    re = f[S_RE]
    rp = f[S_RP]
    sl, cl, so, co, h = geodetic_trig(x, y, z, re, rp)
    nx, ny, nz, ex, ey, ez, dx, dy, dz = ned_from_trig(sl, cl, so, co)
    e2 = 1.0 - (rp * rp) / (re * re)
    lat = f[S_LATREF] * DEG
    lon = f[S_LONREF] * DEG
    alt = f[S_ALTREF]
    slt = math.sin(lat)
    big_n = re / math.sqrt(1.0 - e2 * slt * slt)
    tx = (big_n + alt) * math.cos(lat) * math.cos(lon)
    ty = (big_n + alt) * math.cos(lat) * math.sin(lon)
    tz = (big_n * (1.0 - e2) + alt) * slt
    rx = tx - x
    ry = ty - y
    rz = tz - z
    north = rx * nx + ry * ny + rz * nz
    east = rx * ex + ry * ey + rz * ez
    vn = vx * nx + vy * ny + vz * nz
    ve = vx * ex + vy * ey + vz * ez
    vd = vx * dx + vy * dy + vz * dz
    return north, east, h - alt, vn, ve, vd


@hot
def target_relative(
    nav: np.ndarray, f: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """``(north, east, height, vn, ve, vd)``: the target's horizontal offset from the
    navigated position in the local north-east plane (m), the navigated height above the
    target's altitude ``altref`` (geodetic, m), and the navigated velocity in NED (m/s)."""
    return _relative_from(nav[0], nav[1], nav[2], nav[3], nav[4], nav[5], f)


@hot
def _wrap_deg(a: float) -> float:
    """``a`` (deg) wrapped into (-180, 180]."""
    return a - 360.0 * math.ceil((a - 180.0) / 360.0)


@hot
def _glide(sigma_deg: float, ld: float) -> tuple[float, float, float]:
    """Steady banked glide at lift-to-drag ``ld``: ``(cos gamma, sin gamma, lift factor)``,
    ``gamma`` the glide angle below the horizon (``tan gamma = 1 / (ld cos sigma)``) and
    the lift factor ``L / W = cos gamma / cos sigma`` (the airspeed goes as its root)."""
    cs = math.cos(sigma_deg * DEG)
    if cs < 0.2:
        cs = 0.2
    tg = 1.0 / (ld * cs)
    cg = 1.0 / math.sqrt(1.0 + tg * tg)
    return cg, tg * cg, cg / cs


@hot
def glide_speed(h: float, sigma_deg: float, ld: float, load: float, gpar: np.ndarray) -> float:
    """Steady glide airspeed (m/s) at height ``h`` above the target and bank ``sigma``:
    ``sqrt(2 W (L/W) / (rho(h) S C_L))``, ``load`` = ``2 W / (S C_L)`` times the law's
    speed calibration, ``rho(h)`` the exponential density the law assumes (``gpar``:
    density at the jettison height, :data:`SCALE_HEIGHT_M`)."""
    _, _, lf = _glide(sigma_deg, ld)
    rho = gpar[PF_RHO] * math.exp(-(h - gpar[PF_HJET]) / SCALE_HEIGHT_M)
    return math.sqrt(load * lf / rho)


@hot
def predict_homing(
    north: float, east: float, h: float, heading: float, ld: float, load: float,
    aim: float, wn: float, we: float, gpar: np.ndarray, g: float,
) -> tuple[float, float]:  # fmt: skip
    """Predict a homing glide from now: ``(height above the jettison height when the range
    to the target first falls to ``aim``, range at the jettison height)``.

    The model: steady banked glides at lift-to-drag ``ld`` (:func:`_glide`) and the
    airspeed of :func:`glide_speed`, the bank proportional to the heading error toward the
    target within the bank limit, turns at ``g tan(bank) / V``, drifting with the assumed
    wind. One-second steps. A negative first value: the vehicle reaches the jettison
    height first (short of the aim range by the second).
    """
    hjet = gpar[PF_HJET]
    n = -north  # the vehicle from the target
    e = -east
    psi = heading * DEG
    dt = PREDICT_STEP_S
    for _ in range(PREDICT_STEPS):
        rng = math.sqrt(n * n + e * e)
        if rng <= aim:
            return h - hjet, rng
        if h <= hjet:
            return -1.0, rng
        err = _wrap_deg(math.atan2(-e, -n) / DEG - psi / DEG)
        sig = gpar[PF_KHEAD] * err
        smax = gpar[PF_BANKMAX]
        if sig > smax:
            sig = smax
        if sig < -smax:
            sig = -smax
        cg, sg, _ = _glide(sig, ld)
        v = glide_speed(h, sig, ld, load, gpar)
        psi += g * math.tan(sig * DEG) / v * dt
        n += v * cg * math.cos(psi) * dt + wn * dt
        e += v * cg * math.sin(psi) * dt + we * dt
        h -= v * sg * dt
    return -1.0, math.sqrt(n * n + e * e)


@hot
def parafoil_law(
    t: float, nav: np.ndarray, o: np.ndarray, f: np.ndarray, gpar: np.ndarray, gm: np.ndarray,
    cmd: np.ndarray, cmd_set: np.ndarray,
) -> None:  # fmt: skip
    """Bank command of the parafoil: loiter, then home when a prediction says it is time.

    Goal: reach the jettison height ``h_j`` at range ``R_aim`` from the target, heading
    at it (the powered phase then brakes along its track onto the target). Each cycle
    predicts, from the navigated state, a homing glide (:func:`predict_homing`): if it
    would reach ``R_aim`` with more height to spare than the commit margin (``commit
    spare`` plus :data:`COMMIT_SHARE` of the height left), the vehicle is not committed and
    loiters, flying ``LOITER`` degrees off the line of sight (the side kept unless the
    other needs ``hysteresis`` degrees less turning); once the spare height is gone it
    commits and homes (``phi = 0``, heading at the target; always in the last ``T_f``
    seconds). Committed, a spare height the prediction finds again is burnt in a spiral,
    heading ``phi`` off the line of sight with
    ``cos(phi) = (R - R_aim - V T_f) / (V (T - T_f))`` (``T`` the time to the jettison
    height at the measured sink, ``V`` the horizontal air speed, ``T_f`` a straight
    final approach). The bank is proportional to the heading error, within
    the bank limit (the final-approach limit in the last ``T_f`` seconds, so the
    jettison comes near wings level, at the slower sink). The lift-to-drag ratio is
    measured from the air-relative glide angle and bank in near wings-level flight
    (filtered) and the wind is the one the law assumes (``gpar``).
    """
    north, east, h, vn, ve, vd = target_relative(nav, f)
    hjet = gpar[PF_HJET]
    wn = gpar[PF_WN]
    we = gpar[PF_WE]
    van = vn - wn
    vae = ve - we
    vh = math.sqrt(van * van + vae * vae)
    if vh < 1.0:
        vh = 1.0
    speed = math.sqrt(vh * vh + vd * vd)
    bank_now = gm[G_PF_BANK]
    # measured lift-to-drag: tan(gamma) = 1 / (L/D cos(bank)), filtered from gpar's value
    ld = gm[G_PF_LD]
    if gm[G_PF_N] == 0.0 or ld <= 0.0:
        ld = gpar[PF_LD]
    if vd > 1.0 and abs(bank_now) < LD_BANK_DEG:
        meas = vh / (vd * math.cos(bank_now * DEG))
        if meas > 0.3 and meas < 3.0:
            ld = ld + LD_FILTER * (meas - ld)
    r2 = nav[0] * nav[0] + nav[1] * nav[1] + nav[2] * nav[2]
    g = f[S_MU] / r2
    # speed calibration: measured over modelled airspeed, in near wings-level flight
    cal = gm[G_PF_CAL]
    if gm[G_PF_N] == 0.0 or cal <= 0.0:
        cal = 1.0
    load = 2.0 * o[O_WEIGHT] / gpar[PF_SCL]
    if abs(bank_now) < LD_BANK_DEG and gm[G_PF_N] > 0.0:
        meas = speed / glide_speed(h, bank_now, ld, load, gpar)
        if meas > 0.5 and meas < 2.0:
            cal = cal + LD_FILTER * (meas - cal)
    aim = gpar[PF_AIMBACK]
    heading = math.atan2(vae, van) / DEG
    committed = gm[G_PF_MODE]
    spare, _ = predict_homing(north, east, h, heading, ld, load * cal * cal, aim,
                              wn, we, gpar, g)  # fmt: skip
    margin = gpar[PF_SPARE] + COMMIT_SHARE * (h - hjet)
    if spare <= margin:
        committed = 1.0
    sink = vd if vd > 1.0 else 1.0
    tgo = (h - hjet) / sink
    if tgo < 0.0:
        tgo = 0.0
    an = north - wn * tgo
    ae = east - we * tgo
    rng = math.sqrt(an * an + ae * ae)
    if committed == 0.0:
        phi = gpar[PF_LOITER]
    elif spare <= margin or tgo < gpar[PF_TFINAL]:
        phi = 0.0
    else:
        tf = gpar[PF_TFINAL]
        if tgo > tf + 1.0:
            c = (rng - aim - vh * tf) / (vh * (tgo - tf))
        elif tgo > 0.0:
            c = (rng - aim) / (vh * tgo)
        else:
            c = 1.0
        if c > 1.0:
            c = 1.0
        if c < -1.0:
            c = -1.0
        phi = math.acos(c) / DEG
    bearing = math.atan2(ae, an) / DEG
    side = gm[G_PF_SIDE]
    err_r = _wrap_deg(bearing + phi - heading)
    err_l = _wrap_deg(bearing - phi - heading)
    if side == 0.0:
        side = 1.0 if abs(err_r) <= abs(err_l) else -1.0
    elif side > 0.0 and abs(err_l) + gpar[PF_HYST] < abs(err_r):
        side = -1.0
    elif side < 0.0 and abs(err_r) + gpar[PF_HYST] < abs(err_l):
        side = 1.0
    err = err_r if side > 0.0 else err_l
    bank = gpar[PF_KHEAD] * err
    bmax = gpar[PF_BANKMAX]
    if committed == 1.0 and tgo < gpar[PF_TFINAL] and bmax > gpar[PF_FINALBANK]:
        bmax = gpar[PF_FINALBANK]  # near wings level at the jettison: a slower sink
    if bank > bmax:
        bank = bmax
    if bank < -bmax:
        bank = -bmax
    if h <= hjet:
        bank = 0.0
    cmd[C_BANK] = bank
    cmd_set[C_BANK] = 1
    gm[G_PF_N] += 1.0
    gm[G_PF_SIDE] = side
    gm[G_PF_BANK] = bank
    gm[G_PF_TGO] = tgo
    gm[G_PF_RANGE] = rng
    gm[G_PF_PHI] = phi
    gm[G_PF_MODE] = committed
    gm[G_PF_LD] = ld
    gm[G_PF_SPARE] = spare
    gm[G_PF_CAL] = cal


@hot
def zem_zev(
    tgo: float, rn: float, re_: float, rd: float, vn: float, ve: float, vd: float,
    vfd: float, g: float,
) -> tuple[float, float, float, float, float, float]:  # fmt: skip
    """The energy-optimal control accelerations (beyond gravity) at the start and the end
    of the remaining ``tgo`` seconds that bring position ``r`` (NED, from the aim point)
    and velocity ``v`` to the aim point at velocity ``(0, 0, vfd)`` under gravity ``g``
    (down): ``a(0) = 6 ZEM / tgo^2 - 2 ZEV / tgo``, ``a(tgo) = -6 ZEM / tgo^2 + 4 ZEV /
    tgo``, linear in between (zero-effort miss ``ZEM`` and velocity ``ZEV``)."""
    zn = -(rn + vn * tgo)
    ze = -(re_ + ve * tgo)
    zd = -(rd + vd * tgo + 0.5 * g * tgo * tgo)
    wn = -vn
    we = -ve
    wd = vfd - vd - g * tgo
    k1 = 6.0 / (tgo * tgo)
    k2 = 1.0 / tgo
    return (
        k1 * zn - 2.0 * k2 * wn, k1 * ze - 2.0 * k2 * we, k1 * zd - 2.0 * k2 * wd,
        -k1 * zn + 4.0 * k2 * wn, -k1 * ze + 4.0 * k2 * we, -k1 * zd + 4.0 * k2 * wd,
    )  # fmt: skip


@hot
def _demand(an: float, ae: float, ad: float, amax: float, tan_tilt: float) -> float:
    """How far a thrust acceleration is past its limits: the largest of its magnitude over
    ``amax`` and its tilt's tangent over ``tan_tilt`` (1 at a limit; a downward thrust is
    infinitely past)."""
    up = -ad
    hor = math.sqrt(an * an + ae * ae)
    if up <= 0.0:
        return math.inf
    mag = math.sqrt(an * an + ae * ae + ad * ad) / amax
    tilt = hor / (up * tan_tilt)
    return mag if mag > tilt else tilt


@hot
def _tgo_demand(
    tgo: float, rn: float, re_: float, rd: float, vn: float, ve: float, vd: float,
    vfd: float, g: float, amax: float, tan_tilt: float,
) -> float:  # fmt: skip
    a0n, a0e, a0d, a1n, a1e, a1d = zem_zev(tgo, rn, re_, rd, vn, ve, vd, vfd, g)
    d0 = _demand(a0n, a0e, a0d, amax, tan_tilt)
    d1 = _demand(a1n, a1e, a1d, amax, tan_tilt)
    # a profile that dips below the aim point on the way is no plan
    for k in range(1, DIP_SAMPLES):
        tau = tgo * k / DIP_SAMPLES
        z = rd + vd * tau + 0.5 * (g + a0d) * tau * tau + (a1d - a0d) * tau**3 / (6.0 * tgo)
        if z > 0.0:
            return math.inf
    return d0 if d0 > d1 else d1


@hot
def shortest_tgo(
    rn: float, re_: float, rd: float, vn: float, ve: float, vd: float, vfd: float,
    g: float, amax: float, tan_tilt: float,
) -> float:  # fmt: skip
    """The shortest time-to-go (s) whose ZEM/ZEV profile stays within ``amax`` and the tilt
    limit at both ends (so all along: the profile is linear and the limits convex) and
    does not dip below the aim point; -1 when none up to 600 s does."""
    lo = 0.5
    t = 1.0
    found = False
    while t <= 600.0:
        d = _tgo_demand(t, rn, re_, rd, vn, ve, vd, vfd, g, amax, tan_tilt)
        if d <= 1.0:
            found = True
            break
        lo = t
        t += 0.5 if t < 20.0 else 2.0
    if not found:
        return -1.0
    hi = t
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        if _tgo_demand(mid, rn, re_, rd, vn, ve, vd, vfd, g, amax, tan_tilt) <= 1.0:
            hi = mid
        else:
            lo = mid
    return hi


@hot
def powered_law(
    t: float, nav: np.ndarray, o: np.ndarray, f: np.ndarray, gpar: np.ndarray,
    gm: np.ndarray, cmd: np.ndarray, cmd_set: np.ndarray,
) -> None:  # fmt: skip
    """Throttle and thrust direction of the terminal descent: a coast, ZEM/ZEV to a point
    ``final_height`` above the target at ``final_rate`` down, then a constant-rate vertical
    descent to touchdown holding the target horizontally.

    The coast (the smallest throttle, thrust straight up) lasts while the height left
    exceeds :data:`COAST_MARGIN` constant-deceleration stops at ``plan_fraction`` of full
    thrust, plus the descent over the look-ahead ``coast`` seconds: braking late, hard,
    costs less propellant to gravity than a long burn from the jettison.

    The time-to-go is the shortest whose vertical ZEM/ZEV profile needs at most
    ``plan_fraction`` of full thrust (full thrust when that fraction cannot stop the
    descent); it then counts down while that profile stays within full thrust, and is
    planned afresh when it does not or when it runs out. The horizontal channel shares it.
    The final segment starts when a fresh plan's time-to-go is under 2 s or the vehicle
    is at the final height; there the descent
    rate is held by a proportional law (slowed to a hover while a horizontal offset or
    speed remains, down to :data:`FINAL_MIN_SHARE` of it: :data:`FINAL_OFFSET_M`,
    :data:`FINAL_SPEED_MPS`) and the horizontal offset by a PD law (its speed capped at
    :data:`FINAL_VMAX_MPS` near the target, up to :data:`FINAL_TRANSIT_MPS` far from it),
    within a propellant budget: the descent is sped up to what the propellant left pays
    for, and the offset is given up when its transit would outlast the propellant
    (:data:`FUEL_SHARE`, :data:`FUEL_HEIGHT_M`, :data:`FUEL_STOP_SHARE`; the flow is
    measured from the weight). The navigated position
    is smoothed by a complementary filter (:data:`NAV_GAIN`): it follows the navigated
    velocity and is pulled toward each position fix. The thrust
    vector (mass from the measured weight) is limited to the tilt cone, then to the
    throttle range; the throttle is the vacuum thrust over the law's estimate of full
    thrust (the deck's, corrected by the measured thrust once the engine burns).
    """
    # smooth the navigated position: propagate the estimate with the navigated velocity
    # and pull it toward each position fix by NAV_GAIN (a complementary filter)
    if gm[G_PW_N] == 0.0:
        for k in range(3):
            gm[G_PW_POS + k] = nav[k]
    else:
        step = t - gm[G_PW_T]
        for k in range(3):
            p = gm[G_PW_POS + k] + nav[3 + k] * step
            gm[G_PW_POS + k] = p + NAV_GAIN * (nav[k] - p)
    north, east, h, vn, ve, vd = _relative_from(
        gm[G_PW_POS], gm[G_PW_POS + 1], gm[G_PW_POS + 2], nav[3], nav[4], nav[5], f
    )
    # fly to the aim point: the target moved by the divert offset (north, east, up)
    north += gpar[PW_AIMN]
    east += gpar[PW_AIME]
    h -= gpar[PW_AIMH]
    r2 = nav[0] * nav[0] + nav[1] * nav[1] + nav[2] * nav[2]
    w = f[S_OMEGA]
    # gravity less the centrifugal term's vertical part (a few per mille)
    g = f[S_MU] / r2 - w * w * (nav[0] * nav[0] + nav[1] * nav[1]) / math.sqrt(r2)
    mass = o[O_WEIGHT] / f[S_GO]
    loss = gpar[PW_LOSS]
    tvac = gm[G_PW_TVAC]
    if tvac <= 0.0:
        tvac = gpar[PW_THRUST]
    if o[O_ETA] > 0.2 and o[O_THRUST] > 0.0:
        tvac = 0.8 * tvac + 0.2 * (o[O_THRUST] + loss) / o[O_ETA]
    gm[G_PW_TVAC] = tvac
    eta_min = gpar[PW_ETAMIN]
    eta_max = gpar[PW_ETAMAX]
    tmax = eta_max * tvac - loss
    tmin = eta_min * tvac - loss
    if tmin < 0.0:
        tmin = 0.0
    tan_tilt = math.tan(gpar[PW_TILT] * DEG)
    hf = gpar[PW_HF]
    vf = gpar[PW_VF]
    # position from the aim point above the target (NED)
    rn = -north
    re_ = -east
    rd = hf - h
    dt = t - gm[G_PW_T] if gm[G_PW_N] > 0.0 else 0.0
    phase = gm[G_PW_PHASE]
    tgo = gm[G_PW_TGO]
    coasting = False
    if gm[G_PW_LIT] == 0.0 and gpar[PW_COAST] > 0.0 and rd < 0.0:
        # coast at the smallest throttle until a constant-deceleration stop at the plan's
        # thrust share needs the height left (with COAST_MARGIN)
        net = gpar[PW_MARGIN] * tmax / mass - g
        down = vd if vd > 0.0 else 0.0
        need = down * down / (2.0 * net) if net > 0.0 else math.inf
        if -rd > COAST_MARGIN * need + down * gpar[PW_COAST]:
            coasting = True
    if not coasting:
        gm[G_PW_LIT] = 1.0
    if coasting:
        an = 0.0
        ae = 0.0
        ad = -g  # straight up at the smallest throttle, set by the limits below
        tgo = 0.0
    elif phase == 0.0 and rd < 0.0:
        # the time-to-go is the vertical channel's: the horizontal one shares it, within
        # the tilt cone (a long horizontal divert must not stretch the vertical profile,
        # whose long versions dip below the aim point)
        if gm[G_PW_N] > 0.0 and tgo - dt > 2.0:
            tgo = tgo - dt
            if _tgo_demand(tgo, 0.0, 0.0, rd, 0.0, 0.0, vd, vf, g, tmax / mass, 1e9) > 1.0:
                tgo = 0.0
        else:
            tgo = 0.0
        if tgo <= 0.0:
            # plan with the margin; with full thrust when the margin cannot do it
            amax = gpar[PW_MARGIN] * tmax / mass
            tgo = shortest_tgo(0.0, 0.0, rd, 0.0, 0.0, vd, vf, g, amax, 1e9)
            if tgo < 0.0:
                tgo = shortest_tgo(0.0, 0.0, rd, 0.0, 0.0, vd, vf, g, tmax / mass, 1e9)
            gm[G_PW_SEARCHES] += 1.0
            if tgo >= 0.0 and tgo < 2.0:
                phase = 1.0
    else:
        phase = 1.0
    if coasting:
        pass
    elif phase == 0.0 and tgo < 0.0:
        # no plan stops the descent in time: brake at full thrust, straight up
        an = 0.0
        ae = 0.0
        ad = -2.0 * tmax / mass
        tgo = 0.0
        gm[G_PW_BRAKES] += 1.0
    elif phase == 0.0:
        an, ae, ad, _, _, _ = zem_zev(tgo, rn, re_, rd, vn, ve, vd, vf, g)
    else:
        if gm[G_PW_PHASE] == 0.0:
            gm[G_PW_TFINAL] = t
        # the propellant budget: the rate that reaches the ground (the navigated height
        # plus FUEL_HEIGHT_M) on FUEL_SHARE of the propellant left at the measured flow
        # (the flow at the hover throttle: the measured flow per unit throttle times it)
        flow = gm[G_PW_FLOW] * (mass * g + loss) / tvac
        need = 0.0
        left = math.inf
        hgo = h + FUEL_HEIGHT_M
        if flow > 0.0:
            left = FUEL_SHARE * o[O_WPROP] / flow
            need = hgo / left if left > 0.0 else math.inf
        # PD on the offset, as a velocity command capped at FINAL_VMAX_MPS near the target
        # and up to FINAL_TRANSIT_MPS far from it (what brakes within FINAL_OFFSET_M)
        kd = gpar[PW_KD]
        cn = -gpar[PW_KP] / kd * rn
        ce = -gpar[PW_KP] / kd * re_
        cv = math.sqrt(cn * cn + ce * ce)
        off = math.sqrt(rn * rn + re_ * re_) - FINAL_OFFSET_M
        vcap = math.sqrt(2.0 * FINAL_BRAKE_MPS2 * off) if off > 0.0 else 0.0
        if vcap < FINAL_VMAX_MPS:
            vcap = FINAL_VMAX_MPS
        if vcap > FINAL_TRANSIT_MPS:
            vcap = FINAL_TRANSIT_MPS
        # the transit to the target: accelerate and brake at FINAL_BRAKE_MPS2, cruising at
        # FINAL_TRANSIT_MPS when the offset is long enough
        dist = off if off > 0.0 else 0.0
        if dist * FINAL_BRAKE_MPS2 < FINAL_TRANSIT_MPS * FINAL_TRANSIT_MPS:
            transit = 2.0 * math.sqrt(dist / FINAL_BRAKE_MPS2)
        else:
            transit = dist / FINAL_TRANSIT_MPS + FINAL_TRANSIT_MPS / FINAL_BRAKE_MPS2
        # a fast transit descends only to TRANSIT_HOLD_M (below): the descent to there runs
        # alongside it, the rest comes after it
        above = hgo - TRANSIT_HOLD_M if hgo > TRANSIT_HOLD_M else 0.0
        descent = (transit if transit > above / vf else above / vf) + (hgo - above) / vf
        if need >= FUEL_STOP_SHARE * vf or descent > left:
            vcap = 0.0  # no propellant to reach the target: touch down vertically here
        if cv > vcap:
            sc = vcap / cv if cv > 0.0 else 0.0
            cn *= sc
            ce *= sc
        an = kd * (cn - vn)
        ae = kd * (ce - ve)
        # descend at the final rate once over the target; hold height while a horizontal
        # offset (m) or speed (m/s) remains, so the touchdown is vertical
        hh = (rn * rn + re_ * re_) / (FINAL_OFFSET_M * FINAL_OFFSET_M)
        hv = (vn * vn + ve * ve) / (FINAL_SPEED_MPS * FINAL_SPEED_MPS)
        if vcap == 0.0:
            hh = 0.0  # the offset is given up: only the speed holds the descent
        rate = vf * (FINAL_MIN_SHARE + (1.0 - FINAL_MIN_SHARE) / (1.0 + hh + hv))
        fast = FINAL_VMAX_MPS + FINAL_SPEED_MPS
        if vcap > FINAL_VMAX_MPS or vn * vn + ve * ve > fast * fast:
            # faster than the approach speed: descend only to TRANSIT_HOLD_M and hold there
            # (a touchdown in a fast transit is a crash); the propellant budget below still
            # brings it down in time
            rate = vf if h > TRANSIT_HOLD_M else 0.0
        elif need > rate:
            rate = need if need < vf else vf
        ad = gpar[PW_KV] * (rate - vd) - g
        tgo = 0.0
    # thrust vector: the tilt cone first, then the throttle range
    tn = mass * an
    te = mass * ae
    tu = 0.0 if coasting else -mass * ad
    if tu < 0.0:
        tu = 0.0
    hor = math.sqrt(tn * tn + te * te)
    if hor > tan_tilt * tu:
        sc = tan_tilt * tu / hor
        tn *= sc
        te *= sc
        hor *= sc
    mag = math.sqrt(hor * hor + tu * tu)
    if mag > tmax:
        if tu >= tmax:
            tu = tmax
            tn = 0.0
            te = 0.0
        else:
            sc = math.sqrt(tmax * tmax - tu * tu) / hor
            tn *= sc
            te *= sc
        mag = tmax
    if mag < tmin:
        if mag > 0.0:
            sc = tmin / mag
            tn *= sc
            te *= sc
            tu *= sc
        else:
            tu = tmin
        mag = tmin
    eta = (mag + loss) / tvac
    if eta < eta_min:
        eta = eta_min
    if eta > eta_max:
        eta = eta_max
    yaw, pitch, roll = euler_for_thrust(tn, te, -tu, gpar[PW_PI1T], gpar[PW_YI1T])
    cmd[C_ETA] = eta
    cmd[C_YAW] = yaw
    cmd[C_PITCH] = pitch
    cmd[C_ROLL] = roll
    for k in range(C_ETA, NCMD):
        cmd_set[k] = 1
    tilt = math.atan2(math.sqrt(tn * tn + te * te), tu) / DEG if mag > 0.0 else 0.0
    # the propellant flow per unit throttle, measured from the weight over the last cycle
    # at the throttle then in force (the engine burns from the first cycle)
    if gm[G_PW_N] > 0.0 and dt > 0.0 and o[O_ETA] > 0.0:
        meas = (gm[G_PW_WLAST] - o[O_WEIGHT]) / dt / o[O_ETA]
        if meas > 0.0:
            fl = gm[G_PW_FLOW]
            gm[G_PW_FLOW] = meas if fl <= 0.0 else fl + 0.1 * (meas - fl)
    gm[G_PW_WLAST] = o[O_WEIGHT]
    gm[G_PW_N] += 1.0
    gm[G_PW_TGO] = tgo
    gm[G_PW_PHASE] = phase
    gm[G_PW_T] = t
    if tilt > gm[G_PW_TILTMAX]:
        gm[G_PW_TILTMAX] = tilt
    if eta > gm[G_PW_ETAMAX]:
        gm[G_PW_ETAMAX] = eta
    if gm[G_PW_N] == 1.0 or eta < gm[G_PW_ETAMIN]:
        gm[G_PW_ETAMIN] = eta


@hot
def guide(
    law: int,
    t: float,
    nav: np.ndarray,
    o: np.ndarray,
    f: np.ndarray,
    gpar: np.ndarray,
    gm: np.ndarray,
    cmd: np.ndarray,
    cmd_set: np.ndarray,
) -> None:
    """One guidance cycle of ``law`` at time ``t``: write ``cmd`` and flag ``cmd_set``."""
    for k in range(NCMD):
        cmd_set[k] = 0
    if law == LAW_PARAFOIL:
        parafoil_law(t, nav, o, f, gpar, gm, cmd, cmd_set)
    elif law == LAW_POWERED:
        powered_law(t, nav, o, f, gpar, gm, cmd, cmd_set)
