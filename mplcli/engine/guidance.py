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
"""

from __future__ import annotations

import numpy as np

from mplcli._jit import hot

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
