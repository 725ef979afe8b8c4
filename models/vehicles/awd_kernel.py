"""The AWD car's right-hand side and Jacobian, compiled (numba), on one packed float array.

:meth:`models.vehicles.awd_car.AwdSimulation.core` is the readable, vectorised model; this module is
its twin for one state, compiled, because the stiff solver calls it ~10^5 times per cycle and a
Python-level twin cost ~50 us a call (a Jacobian ~0.5 ms). Tests check both agree to 1e-12.

Everything the right-hand side reads (car, driver, driveline, tyre coefficients, the reference and
route tables) is one float64 array ``D`` built by :func:`pack` (one argument to unbox per call
instead of a dozen: numba's dispatch costs per argument). Layout: the scalars at the indices below,
then the tables at the offsets stored in ``D[O_*]``.
"""

from __future__ import annotations

import math

import numpy as np

from models.drivers import steering_law, traction_law
from models.driveline import active_command, coupling_capacity, coupling_element
from models.jit import njit_cached
from models.magic_formula import PACKED_FIELDS, forces_packed

N_DYN = 23
N_STATES = 34
I_W, I_K, I_A, I_CAP, I_TW, I_S, I_AX, I_AY, I_E = 6, 10, 14, 18, 19, 20, 21, 22, 23

# scalar slots of D
(R, IW, MASS, WB, CG_F, TRACK_F, TRACK_R, CG_H, ROLL_SHARE, DRAG_K, F_ROLL, V_LOW, LOW_DAMP, CARCASS_DAMP,
 BRAKE_W, CP_EXP, LOAD_LAG, IZ, MU_ROAD, REF_DT, ROUTE_DS, ROUTE_N, REF_N, HAS_PATCH, PATCH_A, PATCH_B, MU_LEFT,
 MU_RIGHT, MIN_PREVIEW, PREVIEW_T, USG, SPEED_GAIN, DIST_GAIN, DIST_LIMIT, MAX_DECEL, SLIP_THR, SLIP_BAND,
 HOLD_FORCE, IDLE, GB_EFF, FD_RATIO, FD_EFF, RD_RATIO, RD_EFF, CP_MODE, CP_CAP, CP_PRELOAD, CP_GAIN, CP_LAG,
 BRAKE_FRONT, POWER_SCALE, ENG_N, O_REF, O_ROUTE, O_ENG, O_TYRE, O_SK, O_SA, O_FZ, LOG_GB, LOG_FD,
 LOG_RD, CP_STIFF, CP_DAMP, SLIP_ALLOW, CP_THR, ACT_SHARE, ACT_FADE, ACT_YAW) = range(69)
N_SCALARS = 69
N_TYRE = len(PACKED_FIELDS)  # an int global (numba freezes it; a tuple of str would be unpickled per call)


def pack(sim) -> np.ndarray:
    """D for an :class:`~models.vehicles.awd_car.AwdSimulation` (car, driver, reference, route)."""
    c, dl = sim.car, sim.car.driveline
    st, ctrl = sim.steering, sim.controller
    ref, route = sim.ref, sim.route
    from models.driveline import POWER_SCALE as power_scale

    head = np.zeros(N_SCALARS)
    patch = route.patch
    values = {
        R: c.wheel_radius, IW: c.wheel_inertia, MASS: c.mass, WB: c.wheelbase, CG_F: c.cg_to_front,
        TRACK_F: c.track_front, TRACK_R: c.track_rear, CG_H: c.cg_height, ROLL_SHARE: c.front_roll_share,
        DRAG_K: 0.5 * c.air_density * c.drag_area, F_ROLL: c.rolling_coefficient(), V_LOW: c.v_low,
        LOW_DAMP: c.low_speed_damping, CARCASS_DAMP: c.carcass_damping, BRAKE_W: c.brake_speed_scale,
        CP_EXP: dl.coupling.exponent, CP_THR: dl.coupling.threshold, ACT_SHARE: dl.coupling.active_share,
        ACT_FADE: dl.coupling.active_fade_speed, ACT_YAW: dl.coupling.active_yaw_gain, CP_STIFF: dl.coupling.stiffness, CP_DAMP: dl.coupling.damping, LOAD_LAG: c.load_lag, IZ: c.yaw_inertia, MU_ROAD: c.mu_scale, REF_DT: ref.dt,
        ROUTE_DS: route.ds, ROUTE_N: route.x.size, REF_N: ref.v.size, HAS_PATCH: 0.0 if patch is None else 1.0,
        PATCH_A: 0.0 if patch is None else patch.s_start, PATCH_B: 0.0 if patch is None else patch.s_end,
        MU_LEFT: 0.0 if patch is None else patch.mu_left, MU_RIGHT: 0.0 if patch is None else patch.mu_right,
        MIN_PREVIEW: st.min_preview, PREVIEW_T: st.preview_time, USG: st.understeer_gradient,
        SPEED_GAIN: ctrl.speed_gain, DIST_GAIN: ctrl.distance_gain, DIST_LIMIT: ctrl.distance_limit,
        MAX_DECEL: ctrl.max_deceleration, SLIP_THR: ctrl.slip_threshold, SLIP_BAND: ctrl.slip_band, SLIP_ALLOW: ctrl.slip_speed_allowance,
        HOLD_FORCE: ctrl.hold_force, IDLE: dl.engine.idle_speed, GB_EFF: dl.gearbox.efficiency,
        FD_RATIO: dl.front.ratio, FD_EFF: dl.front.efficiency, RD_RATIO: dl.rear.ratio, RD_EFF: dl.rear.efficiency,
        CP_MODE: dl.coupling.code, CP_CAP: dl.coupling.capacity, CP_PRELOAD: dl.coupling.preload,
        CP_GAIN: dl.coupling.gain, CP_LAG: dl.coupling.lag, BRAKE_FRONT: c.brake_front_share,
        POWER_SCALE: power_scale, ENG_N: len(dl.engine.speeds),
        # eta**tanh(P/P_s) is evaluated as exp(tanh(P/P_s) log eta): one exp instead of a pow per call
        LOG_GB: np.log(dl.gearbox.efficiency), LOG_FD: np.log(dl.front.efficiency), LOG_RD: np.log(dl.rear.efficiency),
    }
    for k, v in values.items():
        head[k] = float(v)
    tables = [np.concatenate([sim.v_aim, sim.a_ff, ref.s]),  # the driver's aim and feed-forward
              np.concatenate([route.x, route.y, route.heading, route.curvature]),
              np.concatenate([np.asarray(dl.engine.speeds, float), np.asarray(dl.engine.torques, float)]),
              c.tyre.packed, sim.sigma_k[:, 0], sim.sigma_a[:, 0], sim.Fz_static[:, 0]]
    assert len(c.tyre.packed) == len(PACKED_FIELDS)
    offset = N_SCALARS
    for slot, tab in zip((O_REF, O_ROUTE, O_ENG, O_TYRE, O_SK, O_SA, O_FZ), tables):
        head[slot] = offset
        offset += tab.size
    return np.concatenate([head] + [np.asarray(t, float) for t in tables])


@njit_cached
def _route_at(D, s):
    """(x, y, heading, curvature) at station s: linear on the grid, straight beyond the end."""
    o = int(D[O_ROUTE])
    m = int(D[ROUTE_N])
    n = m - 1
    q = s / D[ROUTE_DS]
    if q <= 0:
        return D[o], D[o + m], D[o + 2 * m], D[o + 3 * m]
    i = int(q)
    if i >= n:
        over = s - n * D[ROUTE_DS]
        h = D[o + 2 * m + n]
        return D[o + n] + over * math.cos(h), D[o + m + n] + over * math.sin(h), h, 0.0
    f = q - i
    g = 1.0 - f
    return (D[o + i] * g + D[o + i + 1] * f, D[o + m + i] * g + D[o + m + i + 1] * f,
            D[o + 2 * m + i] * g + D[o + 2 * m + i + 1] * f, D[o + 3 * m + i] * g + D[o + 3 * m + i + 1] * f)


@njit_cached
def rhs_into(t, x, i_g, D, dX):
    """dX/dt into ``dX`` for state x at time t in the gear of ratio i_g (the equations of
    :meth:`AwdSimulation.core`, one state)."""
    tyres = np.empty(8)
    rhs_tyres(t, x, i_g, D, dX, tyres, ALL_TYRES)


# The Magic Formula forces depend on the relaxed slips, the loads (load-transfer states) and the
# friction (station) only, each tyre's on its own slips: a Jacobian column of a wheel's slip
# recomputes that tyre alone, the columns of the loads and the station all four, every other column
# none (it reuses the base point's forces): 24 tyre evaluations per Jacobian instead of 96.
ALL_TYRES, NO_TYRE = -1, -2


@njit_cached
def tyres_of_column(j):
    if j >= I_K and j < I_K + 4:
        return j - I_K
    if j >= I_A and j < I_A + 4:
        return j - I_A
    if j == I_S or j == I_AX or j == I_AY:
        return ALL_TYRES
    return NO_TYRE


@njit_cached
def rhs_tyres(t, x, i_g, D, dX, tyres, which):
    """:func:`rhs_into` with the four tyres' (Fx, Fy) in ``tyres``: ``which`` = ALL_TYRES computes
    and stores all four there, NO_TYRE reads all four from there, k (0..3) computes tyre k (not
    stored) and reads the others."""
    sin, cos, tanh, atan = math.sin, math.cos, math.tanh, math.atan
    Rw, Iw, m, L = D[R], D[IW], D[MASS], D[WB]
    a_f = D[CG_F]
    px, py, psi, vx, vy, r = x[0], x[1], x[2], x[3], x[4], x[5]
    cap, theta, s, axl, ayl = x[I_CAP], x[I_TW], x[I_S], x[I_AX], x[I_AY]
    # reference
    o = int(D[O_REF])
    nref = int(D[REF_N])
    q = min(max(t / D[REF_DT], 0.0), nref - 1.000001)
    i = int(q)
    f = q - i
    v_ref = D[o + i] + f * (D[o + i + 1] - D[o + i])
    a_ref = D[o + nref + i] + f * (D[o + nref + i + 1] - D[o + nref + i])
    s_ref = D[o + 2 * nref + i] + f * (D[o + 2 * nref + i + 1] - D[o + 2 * nref + i])
    xr, yr, hr, kr = _route_at(D, s)
    sh, ch = sin(hr), cos(hr)
    lateral_error = -(px - xr) * sh + (py - yr) * ch
    cpsi, spsi = cos(psi), sin(psi)
    vX, vY = vx * cpsi - vy * spsi, vx * spsi + vy * cpsi
    s_dot = (vX * ch + vY * sh) / (1.0 - kr * lateral_error)
    Lp = max(D[MIN_PREVIEW], D[PREVIEW_T] * abs(vx))
    xr2, yr2, hr2, _ = _route_at(D, s + Lp)
    k_ff = kr  # the curvature at the centre of gravity (see models.drivers)
    delta = steering_law(L, L - a_f, D[USG], vx, vy, px, py, psi, xr, yr, hr, kr, Lp, xr2, yr2, hr2, k_ff)
    delta = min(max(delta, -0.6), 0.6)
    td = math.tan(delta)
    # Ackermann: d = atan(u); its cosine and sine are 1/sqrt(1+u^2) and u/sqrt(1+u^2) (no trig)
    u_fl = L * td / (L - 0.5 * D[TRACK_F] * td)
    u_fr = L * td / (L + 0.5 * D[TRACK_F] * td)
    c_fl = 1.0 / math.sqrt(1.0 + u_fl * u_fl)
    c_fr = 1.0 / math.sqrt(1.0 + u_fr * u_fr)
    h_cg = D[CG_H]
    dlong = m * h_cg * axl / (2 * L)
    dlat_f = m * h_cg * ayl * D[ROLL_SHARE] / D[TRACK_F]
    dlat_r = m * h_cg * ayl * (1 - D[ROLL_SHARE]) / D[TRACK_R]
    # driver (speed), engine, gearbox, final drive
    v_ref_load = D[DRAG_K] * v_ref * v_ref + D[F_ROLL] * m * 9.81 * tanh(v_ref / 0.1)
    lim = D[DIST_LIMIT]
    accel = a_ref + D[SPEED_GAIN] * (v_ref - vx) + D[DIST_GAIN] * lim * tanh((s_ref - s) / lim)
    demand = m * max(accel, -D[MAX_DECEL]) + v_ref_load
    hold = min(max(1.0 - v_ref / 0.2, 0.0), 1.0)
    kmax = max(max(x[I_K], x[I_K + 1]), max(x[I_K + 2], x[I_K + 3]))
    drive_force = max(demand, 0.0) * (1 - hold) * traction_law(kmax, vx, D[SLIP_THR], D[SLIP_ALLOW], D[SLIP_BAND])
    brake_force = max(-demand, 0.0) * (1 - hold) + hold * D[HOLD_FORCE]
    gb_eff, fd_ratio, fd_eff = D[GB_EFF], D[FD_RATIO], D[FD_EFF]
    ps = D[POWER_SCALE]
    w_cf = 0.5 * (x[I_W] + x[I_W + 1])
    w_cr = 0.5 * (x[I_W + 2] + x[I_W + 3])
    w_go = fd_ratio * w_cf
    w_gi = i_g * w_go
    w_e = max(w_gi, D[IDLE])
    t_e = drive_force * Rw / (i_g * fd_ratio * gb_eff * fd_eff)
    oe = int(D[O_ENG])
    ne = int(D[ENG_N])
    j = 1
    while j < ne - 1 and w_e > D[oe + j]:
        j += 1
    e0, e1 = D[oe + j - 1], D[oe + j]
    t_max = D[oe + ne + j - 1] + (D[oe + ne + j] - D[oe + ne + j - 1]) * min(max((w_e - e0) / (e1 - e0), 0.0), 1.0)
    t_e = min(t_e, t_max)
    t_go = math.exp(tanh(t_e * w_gi / ps) * D[LOG_GB]) * i_g * t_e
    t_carrier = math.exp(tanh(t_go * w_go / ps) * D[LOG_FD]) * fd_ratio * t_go
    fr = D[F_ROLL]
    ot = int(D[O_TYRE])
    tyre = D[ot:ot + N_TYRE]
    osk, osa, ofz = int(D[O_SK]), int(D[O_SA]), int(D[O_FZ])
    fb = D[BRAKE_FRONT] / 2
    b_f = D[TRACK_F] / 2
    b_r = D[TRACK_R] / 2
    x_r = -(L - a_f)
    v_low, low_damp, carcass = D[V_LOW], D[LOW_DAMP], D[CARCASS_DAMP]
    sum_fx = 0.0
    sum_fy = 0.0
    yaw_moment = 0.0
    rest0 = rest1 = rest2 = rest3 = 0.0
    p_tx = p_ty = p_roll = p_brake = 0.0
    for k in range(4):
        if k == 0:
            cd, sd, xi, yi, dfz, bshare = c_fl, u_fl * c_fl, a_f, b_f, -dlong - dlat_f, fb
        elif k == 1:
            cd, sd, xi, yi, dfz, bshare = c_fr, u_fr * c_fr, a_f, -b_f, -dlong + dlat_f, fb
        elif k == 2:
            cd, sd, xi, yi, dfz, bshare = 1.0, 0.0, x_r, b_r, dlong - dlat_r, 0.5 - fb
        else:
            cd, sd, xi, yi, dfz, bshare = 1.0, 0.0, x_r, -b_r, dlong + dlat_r, 0.5 - fb
        vxi = vx - r * yi
        vyi = vy + r * xi
        Vx = vxi * cd + vyi * sd
        Vy = -vxi * sd + vyi * cd
        Fz = max(D[ofz + k] + dfz, 50.0)
        mu = D[MU_ROAD]
        if D[HAS_PATCH] != 0.0:
            s_w = s + xi
            on = (min(max((s_w - D[PATCH_A]) / 0.5 + 0.5, 0.0), 1.0)
                  * min(max((D[PATCH_B] - s_w) / 0.5 + 0.5, 0.0), 1.0))
            side = D[MU_LEFT] if (k == 0 or k == 2) else D[MU_RIGHT]
            mu = mu + on * (side - mu)
        kap, alp, wk = x[I_K + k], x[I_A + k], x[I_W + k]
        if which == ALL_TYRES:
            Fx_t, Fy_t = forces_packed(tyre, kap, alp, Fz, 0.0, mu)
            tyres[2 * k], tyres[2 * k + 1] = Fx_t, Fy_t
        elif which == k:
            Fx_t, Fy_t = forces_packed(tyre, kap, alp, Fz, 0.0, mu)
        else:
            Fx_t, Fy_t = tyres[2 * k], tyres[2 * k + 1]
        slip_x = Rw * wk - Vx
        absV = abs(Vx)
        low = min(max(1.0 - absV / v_low, 0.0), 1.0) ** 2
        vden = max(absV, v_low)
        drx = slip_x - vden * kap
        dry = Vy - vden * alp
        dX[I_K + k] = drx / D[osk + k]
        dX[I_A + k] = dry / D[osa + k]
        Fx = Fx_t + low_damp * low * slip_x + carcass * drx
        Fy = Fy_t - low_damp * low * Vy - carcass * dry
        Fxb = Fx * cd - Fy * sd
        Fyb = Fx * sd + Fy * cd
        sum_fx += Fxb
        sum_fy += Fyb
        yaw_moment += xi * Fyb - yi * Fxb
        turning = tanh(wk / D[BRAKE_W])
        t_brake = brake_force * Rw * bshare * turning
        t_roll = fr * Fz * Rw * turning
        rest = t_brake + t_roll + Rw * Fx
        if k == 0:
            rest0 = rest
        elif k == 1:
            rest1 = rest
        elif k == 2:
            rest2 = rest
        else:
            rest3 = rest
        p_tx += Fx * slip_x
        p_ty -= Fy * Vy
        p_roll += t_roll * wk
        p_brake += t_brake * wk
    drag = D[DRAG_K] * vx * abs(vx)
    sum_fx -= drag
    # coupling: a friction element between the propshafts (models.driveline, the same functions)
    i_r = D[RD_RATIO]
    w_pf, w_pr = i_r * w_cf, i_r * w_cr
    dw = w_pf - w_pr
    command = active_command(t_carrier, vx, r, kr, i_r, D[ACT_SHARE], D[ACT_FADE], D[ACT_YAW])
    capacity, cap_dot = coupling_capacity(D[CP_MODE], cap, dw, D[CP_CAP], D[CP_PRELOAD], D[CP_GAIN], D[CP_EXP], D[CP_THR],
                                          D[CP_LAG], command)
    t_c, twist_rate, p_coupling = coupling_element(theta, dw, capacity, D[CP_STIFF], D[CP_DAMP])
    t_rear = math.exp(tanh(t_c * w_pr / ps) * D[LOG_RD]) * i_r * t_c
    t_front_each = 0.5 * (t_carrier - i_r * t_c)
    dX[I_W] = (t_front_each - rest0) / Iw
    dX[I_W + 1] = (t_front_each - rest1) / Iw
    dX[I_W + 2] = (0.5 * t_rear - rest2) / Iw
    dX[I_W + 3] = (0.5 * t_rear - rest3) / Iw
    ax = sum_fx / m
    ay = sum_fy / m
    dX[0] = vX
    dX[1] = vY
    dX[2] = r
    dX[3] = ax + r * vy
    dX[4] = ay - r * vx
    dX[5] = yaw_moment / D[IZ]
    dX[I_CAP] = cap_dot
    dX[I_TW] = twist_rate
    dX[I_S] = s_dot
    dX[I_AX] = (ax - axl) / D[LOAD_LAG]
    dX[I_AY] = (ay - ayl) / D[LOAD_LAG]
    dX[I_E] = t_e * w_e
    dX[I_E + 1] = t_e * (w_e - w_gi)
    dX[I_E + 2] = t_e * w_gi - t_go * w_go
    dX[I_E + 3] = t_go * w_go - t_carrier * w_cf
    dX[I_E + 4] = p_coupling
    dX[I_E + 5] = t_c * w_pr - t_rear * w_cr
    dX[I_E + 6] = p_tx
    dX[I_E + 7] = p_ty
    dX[I_E + 8] = p_roll
    dX[I_E + 9] = drag * vx
    dX[I_E + 10] = p_brake


@njit_cached
def rhs(t, x, i_g, D):
    dX = np.empty(N_STATES)
    rhs_into(t, x, i_g, D, dX)
    return dX


@njit_cached
def jacobian(t, x, i_g, D):
    """Forward-difference Jacobian (N_STATES, N_STATES), steps h = 1e-7 max(|x_j|, 1e-2). The energy
    columns are zero (nothing depends on an energy), so only the N_DYN dynamic columns are formed;
    a column recomputes only the tyre forces that depend on its state (:func:`tyres_of_column`)."""
    J = np.zeros((N_STATES, N_STATES))
    f0 = np.empty(N_STATES)
    f1 = np.empty(N_STATES)
    base = np.empty(8)
    scratch = np.empty(8)
    rhs_tyres(t, x, i_g, D, f0, base, ALL_TYRES)
    xp = x.copy()
    for j in range(N_DYN):
        h = 1e-7 * max(abs(x[j]), 1e-2)
        xp[j] = x[j] + h
        which = tyres_of_column(j)
        rhs_tyres(t, xp, i_g, D, f1, scratch if which == ALL_TYRES else base, which)
        xp[j] = x[j]
        for i in range(N_STATES):
            J[i, j] = (f1[i] - f0[i]) / h
    return J


# scipy's odeint calls func(y, t, *args) and Dfun(y, t, *args): these take its argument order, so
# the solver calls the compiled code directly (no Python frame in between).
@njit_cached
def rhs_odeint(x, t, i_g, D):
    return rhs(t, x, i_g, D)


@njit_cached
def jacobian_odeint(x, t, i_g, D):
    return jacobian(t, x, i_g, D)
