"""Index layout shared by the compiler (:mod:`.program`) and the numeric kernel.

The kernel works on flat float arrays; these module-level integers name their slots (numba
treats them as compile-time constants).

- the **state** ``y``: planet-fixed position and planet-relative velocity, mass,
  propellant weight, parachute diameter;
- the **settings** ``s``: every deck input the engine reads (planet, initial state, phase
  inputs, polynomial coefficients), overwritten by each event's assignments;
- the **outputs** ``o``: every variable an event criterion or the trajectory record may
  name (:data:`OUTPUT_NAMES`);
- table **roles**: which table (``cdt``, ``prest``, ...) is in force.
"""

from __future__ import annotations

# --- state vector -------------------------------------------------------------------------
Y_X, Y_Y, Y_Z, Y_VX, Y_VY, Y_VZ, Y_MASS, Y_WPROP, Y_DIAMP = range(9)
NY = 9

# --- outputs ------------------------------------------------------------------------------
OUTPUT_NAMES: tuple[str, ...] = (
    "time", "tdurp", "event", "gdalt", "gdlat", "long", "velr", "azvelr", "gammar",
    "ur", "vr", "wr", "wprop", "weight", "thrust", "eta", "bnkang", "alpha", "beta",
    "diamp1", "cd", "cl", "q", "mach", "rho", "pres", "atem", "uw", "vw",
    "downrange", "crossrange", "xi", "yi", "zi", "vxi", "vyi", "vzi", "cdp1", "hagl",
)  # fmt: skip
(
    O_TIME, O_TDURP, O_EVENT, O_GDALT, O_GDLAT, O_LONG, O_VELR, O_AZVELR, O_GAMMAR,
    O_UR, O_VR, O_WR, O_WPROP, O_WEIGHT, O_THRUST, O_ETA, O_BNKANG, O_ALPHA, O_BETA,
    O_DIAMP1, O_CD, O_CL, O_Q, O_MACH, O_RHO, O_PRES, O_ATEM, O_UW, O_VW,
    O_DOWNRANGE, O_CROSSRANGE, O_XI, O_YI, O_ZI, O_VXI, O_VYI, O_VZI, O_CDP1, O_HAGL,
) = range(39)  # fmt: skip
NOUT = len(OUTPUT_NAMES)

#: Units of the outputs (degrees for angles), for reports and file metadata.
OUTPUT_UNITS: dict[str, str] = {
    "time": "s", "tdurp": "s", "event": "-", "gdalt": "m", "gdlat": "deg", "long": "deg",
    "velr": "m/s", "azvelr": "deg", "gammar": "deg", "ur": "m/s", "vr": "m/s", "wr": "m/s",
    "wprop": "N", "weight": "N", "thrust": "N", "eta": "-", "bnkang": "deg", "alpha": "deg",
    "beta": "deg", "diamp1": "m", "cd": "-", "cl": "-", "q": "Pa", "mach": "-",
    "rho": "kg/m^3", "pres": "Pa", "atem": "K", "uw": "m/s", "vw": "m/s", "downrange": "m",
    "crossrange": "m", "xi": "m", "yi": "m", "zi": "m", "vxi": "m/s", "vyi": "m/s",
    "vzi": "m/s", "cdp1": "-", "hagl": "m",
}  # fmt: skip

#: Criterion aliases: POST names that mean the same output.
OUTPUT_ALIASES: dict[str, str] = {"dynp": "q"}

#: Outputs known before the atmosphere is evaluated (usable by prest/atemt/denkt tables).
STAGE_KINEMATIC = frozenset(
    {"time", "tdurp", "event", "gdalt", "gdlat", "long", "velr", "azvelr", "gammar", "ur",
     "vr", "wr", "wprop", "weight", "diamp1", "bnkang", "alpha", "beta", "eta"}
)  # fmt: skip
#: Outputs known once the atmosphere and winds are evaluated (aero and engine tables).
STAGE_AIR = STAGE_KINEMATIC | {"rho", "pres", "atem", "uw", "vw", "q", "mach"}

# --- settings -----------------------------------------------------------------------------
SETTING_NAMES: tuple[str, ...] = (
    # planet and models (first event only)
    "re", "rp", "mu", "omega", "go", "j2", "j3", "j4", "j5", "j6", "j7", "j8",
    "npc3", "npc4", "npc16", "atmos", "gasr", "gasgam", "atmrho0", "atmhs", "atmtem",
    "lonref", "latrefgd", "altref",
    # initial state (first event only)
    "gdalt", "gdlat", "long", "velr", "azvelr", "gammar", "time",
    "xi", "yi", "zi", "vxi", "vyi", "vzi", "wgtsg", "wjett", "wpropi", "diamp1",
    # phase inputs
    "dt", "pinc", "maxtim", "altmin", "altmax", "sref", "cdm", "clm", "denkm", "vwum",
    "vwvm", "parif1", "drgpk1", "npc32", "iengmf1", "iwpf1", "ispv1",
    "alppc1", "alppc2", "alppc3", "alppc4", "betpc1", "betpc2", "betpc3", "betpc4",
    "bnkpc1", "bnkpc2", "bnkpc3", "bnkpc4", "etapc1", "etapc2", "etapc3", "etapc4",
    "parrho",
    # internal: 1 once the propellant has run out; 1 if a table reads an angle output;
    # the highest zonal degree in use
    "cutoff", "needang", "nmax",
    # internal: the integration method (npc(2); 0 and 1: RK4) and its relative tolerance
    "npc2", "rtol",
    # steering: iguid(1) (0 aero angles, 2 relative Euler angles) and the Euler channels
    "iguid1",
    "yawpc1", "yawpc2", "yawpc3", "yawpc4", "pitpc1", "pitpc2", "pitpc3", "pitpc4",
    "rolpc1", "rolpc2", "rolpc3", "rolpc4",
    # closed-loop guidance: the law, its rate and parameters; navigation errors (NED)
    "guidm", "guidhz",
    *(f"gpar{i}" for i in range(1, 21)),
    *(f"navb{i}" for i in range(1, 7)),
    *(f"navs{i}" for i in range(1, 7)),
    "navsd",
    "navr1", "navr2",
    # internal: the terrain under the vehicle (first event only, from the deck's terrain
    # input; see :mod:`.ground`): its kind, the flat level or the grid's spheroid offset,
    # 1 for planetocentric grid latitudes, the grid spheroid's re and e^2, a local grid's
    # centre and metres per radian north and east, the pool offsets and sizes of the
    # grid's two axes and of its heights
    "trnkind", "trnlev", "trnpc", "trnre", "trne2", "trnlat0", "trnlon0", "trnkn", "trnke",
    "trnx", "trnnx", "trny", "trnny", "trnv",
)  # fmt: skip
S: dict[str, int] = {name: i for i, name in enumerate(SETTING_NAMES)}
NS = len(SETTING_NAMES)

S_RE, S_RP, S_MU, S_OMEGA, S_GO = S["re"], S["rp"], S["mu"], S["omega"], S["go"]
S_J2 = S["j2"]  # J2..J8 are consecutive
S_NPC3, S_NPC4, S_NPC16, S_ATMOS = S["npc3"], S["npc4"], S["npc16"], S["atmos"]
S_GASR, S_GASGAM, S_RHO0, S_HS, S_TEM = (
    S["gasr"], S["gasgam"], S["atmrho0"], S["atmhs"], S["atmtem"],
)  # fmt: skip
S_LONREF, S_LATREF, S_ALTREF = S["lonref"], S["latrefgd"], S["altref"]
S_GDALT, S_GDLAT, S_LONG, S_VELR, S_AZVELR, S_GAMMAR, S_TIME = (
    S["gdalt"], S["gdlat"], S["long"], S["velr"], S["azvelr"], S["gammar"], S["time"],
)  # fmt: skip
S_XI = S["xi"]  # xi, yi, zi, vxi, vyi, vzi are consecutive
S_WGTSG, S_WJETT, S_WPROPI, S_DIAMP1 = S["wgtsg"], S["wjett"], S["wpropi"], S["diamp1"]
S_DT, S_PINC, S_MAXTIM, S_ALTMIN, S_ALTMAX = (
    S["dt"], S["pinc"], S["maxtim"], S["altmin"], S["altmax"],
)  # fmt: skip
S_SREF, S_CDM, S_CLM, S_DENKM, S_VWUM, S_VWVM = (
    S["sref"], S["cdm"], S["clm"], S["denkm"], S["vwum"], S["vwvm"],
)  # fmt: skip
S_PARIF, S_DRGPK, S_NPC32 = S["parif1"], S["drgpk1"], S["npc32"]
S_IENG, S_IWPF, S_ISPV = S["iengmf1"], S["iwpf1"], S["ispv1"]
S_ALPPC, S_BETPC, S_BNKPC, S_ETAPC = S["alppc1"], S["betpc1"], S["bnkpc1"], S["etapc1"]
S_CUTOFF, S_NEEDANG, S_PARRHO = S["cutoff"], S["needang"], S["parrho"]
S_NMAX = S["nmax"]  # internal: highest zonal degree with a non-zero J (1: point mass)
S_NPC2, S_RTOL = S["npc2"], S["rtol"]
S_IGUID1 = S["iguid1"]  # steering mode: 0 aero angles, 2 relative Euler angles
S_YAWPC, S_PITPC, S_ROLPC = S["yawpc1"], S["pitpc1"], S["rolpc1"]
S_GUIDM, S_GUIDHZ, S_NAVSD = S["guidm"], S["guidhz"], S["navsd"]
#: Law parameters gpar(1..NPAR_G) are consecutive from S_GPAR (NPAR_G equals
#: :data:`.guidance.NPAR`; the integrator checks it).
S_GPAR = S["gpar1"]
NPAR_G = 20
#: Navigation bias navb(1..6) and white-noise sigma navs(1..6): north, east, down position
#: (m), then north, east, down velocity (m/s).
S_NAVB, S_NAVS = S["navb1"], S["navs1"]
#: Range-proportional down-position error navr(1..2): bias and white-noise sigma as
#: fractions of the height above altref (a ranging radar's percent-of-range accuracy).
S_NAVR = S["navr1"]
#: iguid(1) codes: steering by aerodynamic angles, or by POST's relative Euler angles.
STEER_AERO, STEER_EULER = 0, 2
S_TRNKIND, S_TRNLEV, S_TRNPC, S_TRNRE, S_TRNE2 = (
    S["trnkind"], S["trnlev"], S["trnpc"], S["trnre"], S["trne2"],
)  # fmt: skip
S_TRNLAT0, S_TRNLON0, S_TRNKN, S_TRNKE = S["trnlat0"], S["trnlon0"], S["trnkn"], S["trnke"]
S_TRNX, S_TRNNX, S_TRNY, S_TRNNY, S_TRNV = (
    S["trnx"], S["trnnx"], S["trny"], S["trnny"], S["trnv"],
)  # fmt: skip
#: trnkind codes: flat at ``altref`` (the default: ``hagl = gdalt - altref``), flat at
#: ``trnlev``, a grid in geodetic (or planetocentric) latitude and east longitude, a grid
#: in north/east metres around a centre (see :mod:`.ground`).
TRN_ALTREF, TRN_FLAT, TRN_LATLON, TRN_LOCAL = range(4)
#: npc(2) codes: the integration method and, for the error-controlled ones, the relative
#: tolerance per step (see :mod:`.integrator`).
INTEGRATORS = {0: ("rk4", 0.0), 1: ("rk4", 0.0), 2: ("dp54", 1e-9), 3: ("dp54", 1e-8),
               4: ("dp54", 1e-7), 5: ("dp54", 1e-6)}  # fmt: skip

#: The first slot of each steering channel's four coefficients, in channel order.
CHANNEL_SLOTS = (S_ALPPC, S_BETPC, S_BNKPC, S_ETAPC, S_YAWPC, S_PITPC, S_ROLPC)
CH_ALPHA, CH_BETA, CH_BANK, CH_ETA, CH_YAW, CH_PITCH, CH_ROLL = range(7)
NCH = 7
#: Per channel, the iguid flag that re-sets (1) or carries over (0) its polynomial at an
#: event (-1: none; the throttle is re-set whenever an event sets an etapc coefficient).
CHANNEL_FLAGS = (6, 7, 8, -1, 9, 10, 11)

# atmosphere model codes (settings slot "atmos")
ATM_NONE, ATM_TABLES, ATM_GLENN, ATM_EXPONENTIAL = range(4)
ATMOS_CODES = {"none": ATM_NONE, "tables": ATM_TABLES, "glenn": ATM_GLENN,
               "exponential": ATM_EXPONENTIAL}  # fmt: skip

# assignment operations: besides setting the slot, what an event does to the state
OP_SET, OP_SET_WEIGHT, OP_SUB_WEIGHT, OP_SET_WPROP, OP_SET_DIAMP = range(5)

# --- the kernel's packed float array F: settings, then J_n by degree, steering laws, range frame
F_JN = NS  # F[F_JN + n] = J_n, n = 0..8
F_G = F_JN + 9  # F[F_G + 5 ch + j]: coefficient j (0..3) of channel ch; j = 4: time origin
F_FRAME = F_G + 5 * NCH  # 12 floats: initial position, heading, right normal, target s, c, R
#: Per table role, the value of a constant (or absent) table in force, resolved once per
#: event (see :func:`.dynamics.resolve_tables`); a varying table's value at the current
#: evaluation is written here by :func:`.dynamics.eval_tables` before it is read.
F_TV = F_FRAME + 12
#: Engine 1's thrust direction in body axes (3 floats), valid while ``pi1t`` and ``yi1t``
#: are both constant (``ti[T_VARY + R_PI1T] == ti[T_VARY + R_YI1T] == 0``).
F_TDIR = F_TV + 12
#: Per role, the segment of its 1-D table found at the current evaluation (a float).
F_SEG = F_TDIR + 3
#: Per steering channel (4 floats each): 1 if its polynomial is a non-zero constant (then
#: its value is that constant, bit for bit, at any time), the value, and the cosine and
#: sine of the value in degrees (see :func:`.dynamics.resolve_channels`).
F_CHC = F_SEG + 12
#: The spheroid's constants of the geodetic conversion, ``e2``, ``ep2 rp`` and ``e2 re``
#: (see :func:`.frames.geodetic_trig`), set once at the first event (the planet is a
#: first-event input).
F_GEO = F_CHC + 4 * NCH
NF = F_GEO + 3

# derivative evaluation levels: RK4 stages, criteria / monitors, full records
LEVEL_STAGE, LEVEL_OUTPUTS, LEVEL_FULL = 0, 1, 2
#: Outputs computed only from LEVEL_OUTPUTS up (or when a table needs them).
ANGLE_OUTPUTS = frozenset({"gdlat", "long", "azvelr", "gammar"})

# --- tables -------------------------------------------------------------------------------
TABLE_ROLES: tuple[str, ...] = (
    "cdt", "clt", "cdp1t", "prest", "atemt", "denkt", "vwut", "vwvt",
    "tvc1t", "ae1t", "pi1t", "yi1t",
)  # fmt: skip
R_CDT, R_CLT, R_CDP1T, R_PREST, R_ATEMT, R_DENKT, R_VWUT, R_VWVT = range(8)
R_TVC1T, R_AE1T, R_PI1T, R_YI1T = range(8, 12)
NROLE = len(TABLE_ROLES)
#: Value of a role with no table: drag/lift/thrust/gimbal 0, density multiplier 1.
ROLE_DEFAULTS = (0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
ROLE_STAGE = {
    "prest": STAGE_KINEMATIC, "atemt": STAGE_KINEMATIC, "denkt": STAGE_KINEMATIC,
    "vwut": STAGE_KINEMATIC | {"rho", "pres", "atem"},
    "vwvt": STAGE_KINEMATIC | {"rho", "pres", "atem"},
}  # fmt: skip
# table header columns (offsets index the table pool)
H_NDIM, H_XVAR, H_YVAR, H_XOFF, H_NX, H_YOFF, H_NY, H_VOFF = range(8)
NH = 8
# table role groups, in the order derivs evaluates them: atmosphere (kinematic variables),
# winds (may also read rho, pres, atem), aerodynamics and engine (may also read q, mach)
G_ATM, G_WIND, G_AERO = range(3)
NGROUP = 3
ROLE_GROUP = (G_AERO, G_AERO, G_AERO, G_ATM, G_ATM, G_ATM, G_WIND, G_WIND,
              G_AERO, G_AERO, G_AERO, G_AERO)  # fmt: skip
# the kernel's packed int array: the table id in force per role; per role 1 if its table
# varies (0: constant or absent, value in F[F_TV + role]); per group the number of varying
# roles and their list; then the table headers row by row
T_VARY = NROLE
T_NVAR = 2 * NROLE
T_VLIST = T_NVAR + NGROUP  # NROLE slots per group
#: Per role, an earlier role (in evaluation order) whose 1-D table has the same variable
#: and breakpoints, so its segment is reused; -1 if none.
T_SHARE = T_VLIST + NGROUP * NROLE
T_HDR = T_SHARE + NROLE

# --- results ------------------------------------------------------------------------------
ST_RUNNING, ST_OK, ST_NAN, ST_IMPACT, ST_MAXTIM, ST_ALTMIN, ST_ALTMAX, ST_STEPS = range(-1, 7)
STATUS_NAMES = {
    ST_OK: "ok", ST_NAN: "nan", ST_IMPACT: "impact", ST_MAXTIM: "maxtim",
    ST_ALTMIN: "altmin", ST_ALTMAX: "altmax", ST_STEPS: "steps",
}  # fmt: skip
EV_NOT_REACHED, EV_FIRED, EV_SKIPPED = 0, 1, 2
#: Safety limit on integration steps per trajectory.
MAX_STEPS = 5_000_000
