"""Closed-form results of the two-inertia vehicle start with a constant clutch torque (derived).

Engine $J_1$ driven by $M_e$, vehicle $J_2$ (referred to the clutch shaft) loaded by a constant
$M_L$, clutch sliding with the constant torque $M_K$ while $\\omega_1 > \\omega_2$:

$$\\omega_1 = \\omega_{10} + \\frac{M_e - M_K}{J_1}t,\\qquad \\omega_2 = \\omega_{20} + \\frac{M_K - M_L}{J_2}t$$
$$t_s = \\frac{\\omega_{10} - \\omega_{20}}{(M_K - M_L)/J_2 - (M_e - M_K)/J_1},\\qquad
W = M_K\\,(\\omega_{10} - \\omega_{20})\\,t_s/2$$

After lock-up both turn together with $a = (M_e - M_L)/(J_1 + J_2)$ and the clutch carries
$(J_2 M_e + J_1 M_L)/(J_1 + J_2)$, which must stay within the clutch capacity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class ClutchStart:
    lockup_time: float | None  # s after engagement; None: the clutch never locks
    lockup_speed: float | None  # rad/s
    friction_energy: float | None  # J
    locked_acceleration: float  # rad/s^2
    locked_clutch_torque: float  # N*m
    note: str = ""


def clutch_start(J1: float, J2: float, Me: float, MK: float, w10: float, w20: float = 0.0,
                 ML: float = 0.0, peak: float = 1.0) -> ClutchStart:
    """Lock-up time, speed and friction work of the constant-torque baseline (see module doc)."""
    a_loc = (Me - ML) / (J1 + J2)
    tau_loc = (J2 * Me + J1 * ML) / (J1 + J2)
    closing = (MK - ML) / J2 - (Me - MK) / J1  # d(w2 - w1)/dt while sliding
    if w10 <= w20:
        return ClutchStart(0.0, w10, 0.0, a_loc, tau_loc, "no slip at the start")
    if closing <= 0.0 or MK <= 0.0:
        need = (Me * J2 + ML * J1) / (J1 + J2)
        return ClutchStart(None, None, None, a_loc, tau_loc,
                           f"clutch torque {MK:.4g} N*m is not above {need:.4g} N*m = (J2*Me + J1*ML)/(J1 + J2), "
                           "so the engine never slows to the vehicle speed: the clutch never locks")
    ts = (w10 - w20) / closing
    ws = w10 + (Me - MK) / J1 * ts
    note = ""
    if abs(tau_loc) > peak * MK:
        note = "after lock-up the clutch needs more torque than its capacity and slips again"
    return ClutchStart(ts, ws, MK * (w10 - w20) * ts / 2.0, a_loc, tau_loc, note)


def clutch_start_speeds(t: np.ndarray, J1: float, J2: float, Me: float, MK: float, w10: float,
                        w20: float = 0.0, ML: float = 0.0, t_engage: float = 0.0):
    """(omega_1, omega_2) of the baseline over time ``t``; free engine before ``t_engage``."""
    t = np.asarray(t, dtype=float)
    w1e = w10 + Me / J1 * t_engage
    res = clutch_start(J1, J2, Me, MK, w1e, w20, ML)
    ts = math.inf if res.lockup_time is None else res.lockup_time
    tau = t - t_engage
    slip_w1 = w1e + (Me - MK) / J1 * tau
    slip_w2 = w20 + (MK - ML) / J2 * tau
    lock_w = (res.lockup_speed if res.lockup_speed is not None else 0.0) + res.locked_acceleration * (tau - ts)
    w1 = np.where(tau < 0, w10 + Me / J1 * t, np.where(tau < ts, slip_w1, lock_w))
    w2 = np.where(tau < 0, w20, np.where(tau < ts, slip_w2, lock_w))
    return w1, w2
