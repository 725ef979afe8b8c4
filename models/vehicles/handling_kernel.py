"""The handling car's right-hand side and Jacobian, compiled (numba), for the time responses.

:meth:`models.vehicles.handling_car.HandlingCar.evaluate` is the readable, vectorised model (trim,
linearisation and the per-sample details use it); this module is its twin for one state, compiled,
because the stiff solver of a step steer calls the right-hand side ~900 times and numpy's per-call
overhead on 4-element arrays made each call ~0.5 ms (~0.4 s CPU for 5 s simulated). Compiled, a call
takes microseconds. tests/models/test_handling_car.py checks both agree.

Everything the kernel reads is one float64 array ``D`` built by :func:`pack`: the scalars at the
indices below, then per-wheel columns of four, then the front and rear tyres' packed coefficients
(front and rear differ by their cornering-stiffness scale).
"""

from __future__ import annotations

import math

import numpy as np

from models.jit import njit_cached
from models.magic_formula import PACKED_FIELDS, forces_packed

N = 31  # states, the order of handling_car.STATES
G = 9.81
(ARB_F, ARB_R, TRACK_F, TRACK_R, K_T, C_T, ACK, RE, MU, F_R, I_W, T_DRIVE, DRAG_K, MS, HS, HA, JY, JX, MASS, JZ,
 K_STEER, I_STEER, C_STEER, J_STEER, R0, FZ0, PTY1, PTY2, SIG_MIN, RELAX, ROLL_CAMBER) = range(31)
N_SCALARS = 31
# per-wheel columns (4 values each), after the scalars
(W_X, W_Y, W_XS, W_TRACK, W_MU, W_KS, W_CS, W_HRC, W_TRAIL, W_XF, W_TOE0, W_TOEG, W_CAM0, W_CAMG, W_SPLIT, W_FS0,
 W_FZ0, W_SIGK, W_SIDE) = range(19)
N_WHEEL_COLS = 19
O_WHEEL = N_SCALARS
O_TYRE = N_SCALARS + 4 * N_WHEEL_COLS
N_TYRE = len(PACKED_FIELDS)  # an int global (numba freezes it)


def pack(car) -> np.ndarray:
    """D for a :class:`~models.vehicles.handling_car.HandlingCar` at its current drive torque."""
    from models.vehicles import handling_car as hc

    p = car.p
    head = np.zeros(N_SCALARS)
    head[[ARB_F, ARB_R, TRACK_F, TRACK_R, K_T, C_T, ACK, RE, MU, F_R, I_W, T_DRIVE, DRAG_K, MS, HS, HA, JY, JX, MASS,
          JZ, K_STEER, I_STEER, C_STEER, J_STEER, R0, FZ0, PTY1, PTY2, SIG_MIN, RELAX, ROLL_CAMBER]] = [
        p.anti_roll_front, p.anti_roll_rear, p.track_front, p.track_rear, p.tyre_vertical_stiffness,
        p.tyre_vertical_damping, p.ackermann * p.track_front / (2 * p.wheelbase), p.rolling_radius, car.mu,
        p.tyre.qsy1, p.wheel_spin_inertia, car.drive_torque, 0.5 * p.air_density * p.drag_area, p.sprung_mass,
        p.sprung_cg_height, car.h_arm, p.sprung_pitch_inertia + p.sprung_mass * p.sprung_cg_height**2,
        p.sprung_roll_inertia + p.sprung_mass * car.h_arm**2, car.m, car.Jz, p.steering_stiffness, p.steering_ratio,
        p.steering_damping, p.steering_inertia, p.tyre.R0, p.tyre.Fz0, hc.PTY1, hc.PTY2, hc.SIGMA_ALPHA_MIN,
        p.relaxation_scale, p.roll_camber]
    cols = [car.x_pos, car.y_pos, car.x_sprung, car.track, car.m_u, car.k_s, car.c_s, car.h_rc, car.trail,
            car.x_force, car.toe0, car.toe_gain, car.camber0, car.camber_gain, car.drive_split, car.F_s0, car.F_z0,
            car.sigma_kappa, hc.SIDE]
    wheels = np.concatenate([np.asarray(c, dtype=float).reshape(4) for c in cols])
    scale_f, scale_r = p.cornering_scale_front, p.cornering_scale_rear
    tyres = [p.tyre.packed.copy(), p.tyre.packed.copy()]
    k = PACKED_FIELDS.index("pky1")
    tyres[0][k] *= scale_f
    tyres[1][k] *= scale_r
    return np.concatenate([head, wheels, tyres[0], tyres[1]])


@njit_cached
def rhs_into(x, delta_H, D, dx):
    vx, vy, r, phi, pr, th, q, z, w = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8]
    steer, steer_rate = x[29], x[30]
    d = np.empty(4)
    F_s = np.empty(4)
    Fz = np.empty(4)
    for i in range(4):
        wc = O_WHEEL + i
        xs, y = D[wc + 4 * W_XS], D[wc + 4 * W_Y]
        z_b = z + y * phi - xs * th
        zd_b = w + y * pr - xs * q
        d[i] = x[9 + i] - z_b
        F_s[i] = D[wc + 4 * W_FS0] + D[wc + 4 * W_KS] * d[i] + D[wc + 4 * W_CS] * (x[13 + i] - zd_b)
        Fz[i] = max(D[wc + 4 * W_FZ0] - D[K_T] * x[9 + i] - D[C_T] * x[13 + i], 0.0)
    arb_f = D[ARB_F] * (d[0] - d[1]) / D[TRACK_F] ** 2
    arb_r = D[ARB_R] * (d[2] - d[3]) / D[TRACK_R] ** 2
    F_s[0] += arb_f
    F_s[1] -= arb_f
    F_s[2] += arb_r
    F_s[3] -= arb_r
    ack = D[ACK] * steer * abs(steer)
    Re = D[RE]
    FX = 0.0
    FY = 0.0
    MZ = 0.0
    Fy_axle = np.zeros(2)
    M_align = 0.0
    Fy_b = np.empty(4)
    for i in range(4):
        wc = O_WHEEL + i
        side = D[wc + 4 * W_SIDE]
        xw, y = D[wc + 4 * W_X], D[wc + 4 * W_Y]
        if i == 0:
            delta = steer + ack
        elif i == 1:
            delta = steer - ack
        else:
            delta = 0.0
        delta -= side * (D[wc + 4 * W_TOE0] + D[wc + 4 * W_TOEG] * d[i])
        gamma = D[ROLL_CAMBER] * (phi - side * D[wc + 4 * W_CAMG] * d[i]) - side * D[wc + 4 * W_CAM0]
        vxw = vx - r * y
        vyw = vy + r * xw
        c, s = math.cos(delta), math.sin(delta)
        Vx = vxw * c + vyw * s
        Vy = -vxw * s + vyw * c
        kap, alp = x[21 + i], x[25 + i]
        t0 = O_TYRE + (0 if i < 2 else N_TYRE)
        Fx_t, Fy_t = forces_packed(D[t0:t0 + N_TYRE], kap, side * alp, Fz[i], side * gamma, D[MU])
        Fy_t *= side  # the right tyres are mirror images of the left ones
        Fxb = Fx_t * c - Fy_t * s
        Fyb = Fx_t * s + Fy_t * c
        Fy_b[i] = Fyb
        FX += Fxb
        FY += Fyb
        MZ += D[wc + 4 * W_XF] * Fyb - y * Fxb
        Fy_axle[0 if i < 2 else 1] += Fyb
        if i < 2:
            M_align -= D[wc + 4 * W_TRAIL] * Fy_t
        aVx = abs(Vx)
        omega = x[17 + i]
        dx[21 + i] = (-(Vx - omega * Re) - aVx * kap) / D[wc + 4 * W_SIGK]
        sig_a = max(D[PTY1] * D[R0] * math.sin(2.0 * math.atan(Fz[i] / (D[PTY2] * D[FZ0]))), D[SIG_MIN]) * D[RELAX]
        dx[25 + i] = (Vy - aVx * alp) / sig_a
        T = D[wc + 4 * W_SPLIT] * D[T_DRIVE]
        dx[17 + i] = (T - Re * Fx_t - D[F_R] * Fz[i] * Re * math.tanh(omega / 0.5)) / D[I_W]
    FX -= D[DRAG_K] * vx * abs(vx)
    ms, hs, ha, m = D[MS], D[HS], D[HA], D[MASS]
    MY = ms * G * hs * th
    MX = ms * G * ha * phi
    sumFs = 0.0
    for i in range(4):
        wc = O_WHEEL + i
        MY -= D[wc + 4 * W_XS] * F_s[i]
        MX += D[wc + 4 * W_Y] * F_s[i]
        sumFs += F_s[i]
    Jy, Jx = D[JY], D[JX]
    det = m * Jy - (ms * hs) ** 2
    a_x = (Jy * FX - ms * hs * MY) / det
    dq = (m * MY - ms * hs * FX) / det
    det = m * Jx - (ms * ha) ** 2
    a_y = (Jx * FY + ms * ha * MX) / det
    dp = (m * MX + ms * ha * FY) / det
    dx[0] = a_x + vy * r
    dx[1] = a_y - vx * r
    dx[2] = MZ / D[JZ]
    dx[3] = pr
    dx[4] = dp
    dx[5] = q
    dx[6] = dq
    dx[7] = w
    dx[8] = (sumFs - ms * G) / ms
    for i in range(4):
        wc = O_WHEEL + i
        side = D[wc + 4 * W_SIDE]
        couple = Fy_axle[0 if i < 2 else 1] * D[wc + 4 * W_HRC] / D[wc + 4 * W_TRACK] * side
        mu_i = D[wc + 4 * W_MU]
        dx[9 + i] = x[13 + i]
        dx[13 + i] = (Fz[i] - F_s[i] - mu_i * G + couple) / mu_i
    dx[29] = steer_rate
    dx[30] = (D[K_STEER] * (delta_H / D[I_STEER] - steer) - D[C_STEER] * steer_rate + M_align) / D[J_STEER]


@njit_cached
def rhs(x, delta_H, D):
    dx = np.empty(N)
    rhs_into(x, delta_H, D, dx)
    return dx


@njit_cached
def jacobian(x, delta_H, D, typical):
    """Central-difference Jacobian (N, N) with per-state steps h_j = 1e-6 typical_j: the states'
    scales differ by six decades (omega ~ 100 rad/s, z_u ~ 1e-4 m)."""
    J = np.empty((N, N))
    fp = np.empty(N)
    fm = np.empty(N)
    xp = x.copy()
    for j in range(N):
        h = 1e-6 * typical[j]
        xp[j] = x[j] + h
        rhs_into(xp, delta_H, D, fp)
        xp[j] = x[j] - h
        rhs_into(xp, delta_H, D, fm)
        xp[j] = x[j]
        for i in range(N):
            J[i, j] = (fp[i] - fm[i]) / (2 * h)
    return J
