"""A planar two-track car with torque-on-demand four-wheel drive, driven over a cycle on a route.

States (one flat array, CommonRoad style; :data:`STATE_NAMES`):
    x, y, heading            position of the centre of gravity and yaw angle (world frame)
    vx, vy, yaw_rate         body-frame velocity and yaw rate
    w_fl, w_fr, w_rl, w_rr   wheel speeds
    kappa_*, alpha_*         transient (relaxed) slip of each tyre (MF relaxation length, section 2.3)
    coupling_capacity        the on-demand coupling's lagged torque capacity
    coupling_twist           the twist of the shafts' compliance in series with the coupling plates
    station                  the car's arc length along the route (projection of the CG)
    ax_load, ay_load         accelerations the load transfer sees (suspension lag)
    E_*                      energy integrals: engine work and every loss (item 4 of the issue)

Equations (body frame, ISO axes x forward, y left, z up):
    m (dvx/dt - r vy) = sum Fx_i - F_drag,   m (dvy/dt + r vx) = sum Fy_i,   Iz dr/dt = sum (x_i Fy_i - y_i Fx_i)
    Iw dw_i/dt = T_drive,i - T_brake,i - T_roll,i - Re Fx_i
    sigma_k dkappa_i/dt = (Re w_i - Vx_i) - max(|Vx_i|, v_low) kappa_i
    sigma_a dalpha_i/dt = Vy_i - max(|Vx_i|, v_low) alpha_i
with (Vx_i, Vy_i) the wheel-centre velocity in wheel axes, tyre forces from the Magic Formula
(:mod:`models.magic_formula`, combined slip) at the relaxed slips, loads from static weight plus
longitudinal and lateral load transfer, and the drive torques from :mod:`models.driveline`. The
relaxation form has no 1/|Vx|: the model is defined through standstill (urban-1080 stops 11 times).
Below ``v_low`` a tyre damping (MF-Tyre's low-speed damping) keeps the car from ringing on its
tyre carcass when it stops.

Numerics (reference section 7): the model is stiff at low speed (wheel modes, brake friction at
standstill, a sticking coupling), so it is integrated by LSODA (scipy ``odeint``, the compiled
ODEPACK solver that switches between Adams and BDF itself), in segments between gear shifts (the
gear is a known function of time: the shift schedule runs on the reference speed). The solver's
right-hand side and forward-difference Jacobian are compiled twins of :meth:`AwdSimulation.core`
(:mod:`models.vehicles.awd_kernel`, numba, cached on disk) that odeint calls directly. Why odeint
and not a compiled integrator of our own: with the compiled callbacks a 1080 s cycle costs ~1 s
CPU, of which the compiled RHS + Jacobian are about two thirds and odeint's Python-callback
wrapping and its own work the rest (cProfile, benchmarks/bench_awd.py); the Jacobian's columns of
states the tyre forces do not depend on reuse the base point's forces. The solution does not
depend on the output times (:meth:`AwdSimulation.run`), so extrema read from its dense output are
properties of the solution, not of a sampling grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np
from scipy.integrate import odeint

from models.cycles import Patch, Reference, Route
from models.drivers import PreviewSteering, SpeedController
from models.driveline import (ACTIVE, ON_DEMAND, Driveline, active_command, coupling_capacity, coupling_element,
                              efficiency_output)
from models.magic_formula import MagicFormulaTyre
from models.vehicles import awd_kernel as _kernel

GRAVITY = 9.81
WHEELS = ("fl", "fr", "rl", "rr")
ENERGY_NAMES = ("engine", "launch_clutch", "gearbox", "front_diff", "coupling", "rear_diff",
                "tyre_longitudinal", "tyre_lateral", "rolling", "drag", "brakes")
LOSS_NAMES = ENERGY_NAMES[1:]
STATE_NAMES = (["x", "y", "heading", "vx", "vy", "yaw_rate"] + [f"w_{w}" for w in WHEELS]
               + [f"kappa_{w}" for w in WHEELS] + [f"alpha_{w}" for w in WHEELS]
               + ["coupling_capacity", "coupling_twist", "station", "ax_load", "ay_load"]
               + [f"E_{e}" for e in ENERGY_NAMES])
N_DYN, N_STATES = _kernel.N_DYN, _kernel.N_STATES
I_W, I_K, I_A, I_CAP, I_TW, I_S, I_AX, I_AY, I_E = (_kernel.I_W, _kernel.I_K, _kernel.I_A, _kernel.I_CAP, _kernel.I_TW,
                                                    _kernel.I_S, _kernel.I_AX, _kernel.I_AY, _kernel.I_E)
assert len(STATE_NAMES) == N_STATES
MAX_STEP = 0.25  # s, the solver's largest step (a quarter of the cycle's sampling interval)
FIRST_STEP = 1e-4  # s, the solver's first step in each segment (fixed: see AwdSimulation.run)


@dataclass(frozen=True)
class AwdCar:
    mass: float = 1600.0  # kg
    yaw_inertia: float = 2600.0  # kg m^2
    cg_to_front: float = 1.10  # m (a)
    cg_to_rear: float = 1.55  # m (b)
    track_front: float = 1.55  # m
    track_rear: float = 1.55  # m
    cg_height: float = 0.55  # m
    front_roll_share: float = 0.55  # share of the lateral load transfer on the front axle
    wheel_radius: float = 0.30  # m, effective rolling radius
    wheel_inertia: float = 1.1  # kg m^2 per wheel (with brake disc and half shaft)
    drag_area: float = 0.70  # c_d A, m^2
    air_density: float = 1.2  # kg/m^3
    brake_front_share: float = 0.65
    steering_ratio: float = 16.0
    # the book tyre without its offset terms (conicity and ply-steer shifts PHX, PHY, PVY): they give
    # a force at zero slip, which would push a standing car and is no part of the energy study
    tyre: MagicFormulaTyre = field(default_factory=lambda: MagicFormulaTyre.pacejka_205_60r15(
        phx1=0.0, phx2=0.0, phy1=0.0, phy2=0.0, pvy1=0.0, pvy2=0.0))
    mu_scale: float = 1.0  # road friction scale on the whole route (the patch sets its own values)
    driveline: Driveline = field(default_factory=Driveline)
    load_lag: float = 0.05  # s, time constant of the load transfer (pitch and roll)
    v_low: float = 1.0  # m/s, below this the slip is taken against v_low and the tyre damps
    low_speed_damping: float = 15e3  # N s/m per tyre at standstill (fades out at v_low)
    # carcass damping: a damper in parallel with the carcass spring of the relaxation model, force
    # d * sigma * dkappa'/dt (zero in steady slip). Without it the wheel-on-carcass mode
    # (sqrt(C_Fx Re^2 / Iw) ~ 180 rad/s) is damped by |Vx|/sigma only (zeta ~ 0.05): it rings and the
    # stiff solver must resolve it. 2000 N s/m gives zeta ~ 0.5 (an assumption; no published value).
    carcass_damping: float = 2000.0  # N s/m per tyre, longitudinal and lateral
    brake_speed_scale: float = 0.2  # rad/s, the brakes' friction law tanh(w/w_eps)

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front + self.cg_to_rear

    def with_coupling(self, **changes) -> "AwdCar":
        return replace(self, driveline=replace(self.driveline, coupling=replace(self.driveline.coupling, **changes)))

    def static_loads(self) -> np.ndarray:
        L = self.wheelbase
        f = self.mass * GRAVITY * self.cg_to_rear / (2 * L)
        r = self.mass * GRAVITY * self.cg_to_front / (2 * L)
        return np.array([f, f, r, r])

    def understeer_gradient(self) -> float:
        """eta = (m/L)(b/C_f - a/C_r) [rad per m/s^2] from the tyres' cornering stiffness at static load."""
        Fz = self.static_loads()
        cf = -2 * float(self.tyre.cornering_stiffness(Fz[0], mu_scale=self.mu_scale))
        cr = -2 * float(self.tyre.cornering_stiffness(Fz[2], mu_scale=self.mu_scale))
        return self.mass / self.wheelbase * (self.cg_to_rear / cf - self.cg_to_front / cr)

    def rolling_coefficient(self) -> float:
        return self.tyre.rolling_resistance_coefficient()

    def road_load(self, v):
        """Drag plus rolling resistance at speed v (straight, steady) [N], for the driver's feed-forward."""
        v = np.asarray(v, dtype=float)
        moving = np.tanh(v / 0.1)
        return 0.5 * self.air_density * self.drag_area * v * v + self.rolling_coefficient() * self.mass * GRAVITY * moving


@dataclass
class SimulationResult:
    t: np.ndarray
    states: np.ndarray  # (N_STATES, len(t))
    outputs: dict[str, np.ndarray]
    gear: np.ndarray
    rhs_calls: int
    jac_calls: int
    segments: int
    extra_t: np.ndarray = field(default_factory=lambda: np.empty(0))  # the run's extra_times
    extra: np.ndarray = field(default_factory=lambda: np.empty((N_STATES, 0)))  # the states there
    segment_states: dict[float, np.ndarray] = field(default_factory=dict)  # the state at each segment start
    def state(self, name: str) -> np.ndarray:
        return self.states[STATE_NAMES.index(name)]

    def energy(self, name: str) -> np.ndarray:
        return self.states[I_E + ENERGY_NAMES.index(name)]

    def segment_state(self, t: float) -> np.ndarray | None:
        """The state at the segment start (or the run's end) t, None if no segment starts there."""
        for ts, x in self.segment_states.items():
            if abs(ts - t) <= 1e-6:
                return x
        return None


class AwdSimulation:
    """One car on one route following one reference; :meth:`run` integrates a time window."""

    def __init__(self, car: AwdCar, ref: Reference, route: Route,
                 controller: SpeedController | None = None, steering: PreviewSteering | None = None):
        self.car, self.ref, self.route = car, ref, route
        self.controller = controller or SpeedController()
        self.steering = steering or PreviewSteering(understeer_gradient=car.understeer_gradient())
        c = car
        self.x_i = np.array([c.cg_to_front, c.cg_to_front, -c.cg_to_rear, -c.cg_to_rear])[:, None]
        self.y_i = np.array([c.track_front / 2, -c.track_front / 2, c.track_rear / 2, -c.track_rear / 2])[:, None]
        self.Fz_static = c.static_loads()[:, None]
        sk, sa = c.tyre.relaxation_lengths(c.static_loads())
        self.sigma_k, self.sigma_a = np.asarray(sk)[:, None], np.asarray(sa)[:, None]
        self.left = np.array([True, False, True, False])[:, None]
        self.gear_ratios = np.asarray(c.driveline.gearbox.ratios)
        self.gear_of_ref = c.driveline.gearbox.schedule(ref.v)
        # what the driver aims at (the cycle smoothed over its window, and that speed's slope as the
        # feed-forward), not the cycle itself: the cycle is only what the outputs show as v_ref
        self.v_aim, self.a_ff = self.controller.aim(ref.t, ref.v, ref.s)
        self.rhs_calls = 0
        self.jac_calls = 0
        self._D = _kernel.pack(self)

    # -- the right-hand side, vectorised over columns ---------------------------------------------

    def _reference(self, t):
        """(the driver's aim speed, its feed-forward acceleration, the cycle's distance, the cycle's
        speed) at time(s) t: linear on the reference grid, as the compiled kernel reads its tables."""
        ref = self.ref
        q = np.clip(np.asarray(t, dtype=float) / ref.dt, 0.0, ref.t.size - 1.000001)
        i = q.astype(int)
        f = q - i

        def at(table):
            return table[i] + f * (table[i + 1] - table[i])

        return at(self.v_aim), at(self.a_ff), at(ref.s), at(ref.v)

    def _friction(self, station):
        """Friction scale of each wheel (4, k): the car's mu_scale, or the patch's left/right values
        where a wheel's station is on the patch (edges blended over 0.5 m)."""
        c = self.car
        mu = np.full((4,) + np.shape(station), c.mu_scale)
        patch: Patch | None = self.route.patch
        if patch is None:
            return mu
        s_w = station + self.x_i  # wheel stations (4, k)
        edge = 0.5
        on = np.clip((s_w - patch.s_start) / edge + 0.5, 0, 1) * np.clip((patch.s_end - s_w) / edge + 0.5, 0, 1)
        side = np.where(self.left, patch.mu_left, patch.mu_right)
        return mu + on * (side - mu)

    def core(self, t, X, gear, outputs: bool = False):
        """dX/dt for states X (N_STATES, k) at time(s) t in gear index ``gear`` (int or (k,));
        with ``outputs`` also a dict of every signal."""
        c, dl = self.car, self.car.driveline
        R, Iw, m = c.wheel_radius, c.wheel_inertia, c.mass
        L = c.wheelbase
        px, py, psi, vx, vy, r = X[0], X[1], X[2], X[3], X[4], X[5]
        w = X[I_W:I_W + 4]
        kap = X[I_K:I_K + 4]
        alp = X[I_A:I_A + 4]
        cap, theta, s, axl, ayl = X[I_CAP], X[I_TW], X[I_S], X[I_AX], X[I_AY]

        v_ref, a_ref, s_ref, v_cycle = self._reference(t)
        xr, yr, hr, kr = self.route.lookup(s)
        sh, ch = np.sin(hr), np.cos(hr)
        lateral_error = -(px - xr) * sh + (py - yr) * ch
        cpsi, spsi = np.cos(psi), np.sin(psi)
        vX, vY = vx * cpsi - vy * spsi, vx * spsi + vy * cpsi
        s_dot = (vX * ch + vY * sh) / (1.0 - kr * lateral_error)

        # -- driver: steering (preview) -----------------------------------------------------
        st = self.steering
        Lp = st.preview_distance(vx)
        preview = self.route.lookup(s + Lp)
        k_ff = kr  # the curvature at the centre of gravity (see models.drivers)
        delta = np.clip(st.road_wheel_angle(L, c.cg_to_rear, vx, vy, px, py, psi, (xr, yr, hr), kr, Lp, preview,
                                            k_ff), -0.6, 0.6)
        td = np.tan(delta)
        d_fl = np.arctan(L * td / (L - 0.5 * c.track_front * td))  # Ackermann
        d_fr = np.arctan(L * td / (L + 0.5 * c.track_front * td))
        zero = np.zeros_like(delta)
        deltas = np.stack([d_fl, d_fr, zero, zero])
        cd, sd = np.cos(deltas), np.sin(deltas)

        # -- tyre kinematics, loads, forces -------------------------------------------------
        vxi = vx - r * self.y_i
        vyi = vy + r * self.x_i
        Vx = vxi * cd + vyi * sd
        Vy = -vxi * sd + vyi * cd
        dlong = m * c.cg_height * axl / (2 * L)
        dlat_f = m * c.cg_height * ayl * c.front_roll_share / c.track_front
        dlat_r = m * c.cg_height * ayl * (1 - c.front_roll_share) / c.track_rear
        Fz = self.Fz_static + np.stack([-dlong - dlat_f, -dlong + dlat_f, dlong - dlat_r, dlong + dlat_r])
        Fz = np.maximum(Fz, 50.0)
        mu = self._friction(s)
        Fx_t, Fy_t = c.tyre.forces(kap, alp, Fz, 0.0, mu)
        slip_x = R * w - Vx  # = -Vsx, positive when the wheel turns faster than it rolls
        absV = np.abs(Vx)
        low = np.clip(1.0 - absV / c.v_low, 0.0, 1.0) ** 2
        vden = np.maximum(absV, c.v_low)
        deflection_rate_x = slip_x - vden * kap  # = sigma_k dkappa'/dt
        deflection_rate_y = Vy - vden * alp  # = sigma_a dalpha'/dt
        kap_dot = deflection_rate_x / self.sigma_k
        alp_dot = deflection_rate_y / self.sigma_a
        Fx = Fx_t + c.low_speed_damping * low * slip_x + c.carcass_damping * deflection_rate_x
        Fy = Fy_t - c.low_speed_damping * low * Vy - c.carcass_damping * deflection_rate_y
        Fxb = Fx * cd - Fy * sd
        Fyb = Fx * sd + Fy * cd
        drag = 0.5 * c.air_density * c.drag_area * vx * np.abs(vx)
        sum_fx = Fxb.sum(axis=0) - drag
        sum_fy = Fyb.sum(axis=0)
        yaw_moment = (self.x_i * Fyb - self.y_i * Fxb).sum(axis=0)

        # -- driver: speed; engine, gearbox, front differential ----------------------------------
        ctrl = self.controller
        demand = ctrl.wheel_force(m, v_ref, a_ref, s_ref, vx, s, c.road_load(v_ref))
        hold = ctrl.hold_weight(v_ref)
        drive_force = np.maximum(demand, 0.0) * (1 - hold) * ctrl.traction_factor(kap.max(axis=0), vx)
        brake_force = np.maximum(-demand, 0.0) * (1 - hold) + hold * ctrl.hold_force
        i_g = self.gear_ratios[gear]
        gb, fd, rd = dl.gearbox, dl.front, dl.rear
        w_cf = 0.5 * (w[0] + w[1])
        w_cr = 0.5 * (w[2] + w[3])
        w_go = fd.ratio * w_cf  # gearbox output speed
        w_gi = i_g * w_go  # gearbox input speed (the launch clutch's driven side)
        w_e = np.maximum(w_gi, dl.engine.idle_speed)
        t_e = drive_force * R / (i_g * fd.ratio * gb.efficiency * fd.efficiency)
        t_e = np.minimum(t_e, dl.engine.max_torque(w_e))
        t_go = efficiency_output(t_e, w_gi, i_g, gb.efficiency)
        t_carrier = efficiency_output(t_go, w_go, fd.ratio, fd.efficiency)

        # -- brakes, rolling resistance -----------------------------------------------------------
        b_share = np.array([c.brake_front_share, c.brake_front_share, 1 - c.brake_front_share,
                            1 - c.brake_front_share])[:, None] / 2
        turning = np.tanh(w / c.brake_speed_scale)
        t_brake = brake_force * R * b_share * turning
        t_roll = c.rolling_coefficient() * Fz * R * turning
        rest = t_brake + t_roll + R * Fx  # torques holding each wheel back

        # -- coupling: friction element between the propshafts ----------------------------------
        cp = dl.coupling
        i_r = rd.ratio
        w_pf, w_pr = i_r * w_cf, i_r * w_cr
        dw = w_pf - w_pr
        command = active_command(t_carrier, vx, r, kr, i_r, cp.active_share, cp.active_fade_speed, cp.active_yaw_gain)
        capacity, cap_dot = coupling_capacity(cp.code, cap, dw, cp.capacity, cp.preload, cp.gain, cp.exponent, cp.threshold,
                                              cp.lag, command)
        t_c, twist_rate, p_coupling = coupling_element(theta, dw, capacity, cp.stiffness, cp.damping)
        t_rear = efficiency_output(t_c, w_pr, i_r, rd.efficiency)
        t_front_each = 0.5 * (t_carrier - i_r * t_c)
        t_drive = np.stack([t_front_each, t_front_each, 0.5 * t_rear, 0.5 * t_rear])
        w_dot = (t_drive - rest) / Iw

        # -- body -------------------------------------------------------------------------------
        ax = sum_fx / m
        ay = sum_fy / m
        dX = np.empty_like(X)
        dX[0], dX[1], dX[2] = vX, vY, r
        dX[3] = ax + r * vy
        dX[4] = ay - r * vx
        dX[5] = yaw_moment / c.yaw_inertia
        dX[I_W:I_W + 4] = w_dot
        dX[I_K:I_K + 4] = kap_dot
        dX[I_A:I_A + 4] = alp_dot
        dX[I_CAP] = cap_dot
        dX[I_TW] = twist_rate
        dX[I_S] = s_dot
        dX[I_AX] = (ax - axl) / c.load_lag
        dX[I_AY] = (ay - ayl) / c.load_lag

        # -- powers (each loss in closed form; their integrals are states) -----------------------
        p_tyre_x = Fx * slip_x
        p_tyre_y = -Fy * Vy
        powers = [
            t_e * w_e,  # engine
            t_e * (w_e - w_gi),  # launch clutch slip below idle
            t_e * w_gi - t_go * w_go,  # gearbox
            t_go * w_go - t_carrier * w_cf,  # front differential (final drive)
            p_coupling,  # coupling: plate friction and damper (t_c dw less the spring's stored power)
            t_c * w_pr - t_rear * w_cr,  # rear differential
            p_tyre_x.sum(axis=0),
            p_tyre_y.sum(axis=0),
            (t_roll * w).sum(axis=0),
            drag * vx,
            (t_brake * w).sum(axis=0),
        ]
        for k, p in enumerate(powers):
            dX[I_E + k] = p
        if not outputs:
            return dX
        out = {
            "v_ref": v_cycle, "v_aim": v_ref, "s_ref": s_ref, "lateral_error": lateral_error, "delta": delta,
            "steering_wheel_angle": delta * c.steering_ratio, "engine_speed": w_e, "engine_torque": t_e,
            "coupling_torque": t_c, "coupling_capacity": capacity, "coupling_twist_rate": twist_rate, "prop_front_speed": w_pf,
            "prop_rear_speed": w_pr, "prop_speed_difference": dw, "ax": ax, "ay": ay,
            "body_slip_angle": np.arctan2(vy, np.maximum(np.abs(vx), 0.5)), "gear": np.asarray(gear) + 1 + 0 * vx,
            "carrier_torque_front": t_carrier, "rear_axle_torque": t_rear,
        }
        for k, name in enumerate(WHEELS):
            out[f"drive_torque_{name}"] = t_drive[k]
            out[f"brake_torque_{name}"] = t_brake[k]
            out[f"Fx_{name}"] = Fx[k]
            out[f"Fy_{name}"] = Fy[k]
            out[f"Fz_{name}"] = Fz[k]
            out[f"slip_{name}"] = kap[k]
            out[f"slip_angle_{name}"] = alp[k]
            out[f"mu_{name}"] = mu[k]
        for k, name in enumerate(ENERGY_NAMES):
            out[f"P_{name}"] = powers[k]
        return dX, out

    # -- integration ----------------------------------------------------------------------------


    def _rhs_vectorised(self, x, t, gear):
        return self.core(t, x[:, None], gear)[:, 0]

    # -- the same right-hand side, compiled, for the solver -------------------------------------

    def _rhs_scalar(self, X, t, gear):
        """:meth:`core` for one state, compiled (:mod:`models.vehicles.awd_kernel`): the solver's
        right-hand side; tests check both agree."""
        return _kernel.rhs(float(t), np.ascontiguousarray(X, dtype=float), float(self.gear_ratios[gear]), self._D)

    def _jac(self, x, t, gear):
        return _kernel.jacobian(float(t), x, float(self.gear_ratios[gear]), self._D)

    def initial_state(self, t0: float) -> np.ndarray:
        """At the reference's place and speed at t0, on the route, rolling freely, no slip."""
        _, _, s0, v0 = self._reference(t0)
        v0, s0 = float(v0), float(s0)
        xr, yr, hr, _ = self.route.lookup(s0)
        x = np.zeros(N_STATES)
        x[0], x[1], x[2], x[3] = float(xr), float(yr), float(hr), v0
        x[I_W:I_W + 4] = v0 / self.car.wheel_radius
        x[I_S] = s0
        cp = self.car.driveline.coupling
        x[I_CAP] = cp.preload if cp.mode in (ON_DEMAND, ACTIVE) else 0.0
        return x

    def segments(self, t0: float, t1: float) -> tuple[list[float], list[int]]:
        """Gear segments of [t0, t1]: the bounds (t0, every shift time, t1) and each segment's gear
        index. The shift schedule runs on the reference grid, so the shift times are the same in
        every window that contains them."""
        ref = self.ref
        i0, i1 = int(round(t0 / ref.dt)), int(round(t1 / ref.dt))
        g = self.gear_of_ref[i0:i1 + 1]
        change = np.flatnonzero(np.diff(g)) + 1
        return [t0] + [float(ref.t[i0 + k]) for k in change] + [t1], [int(g[0])] + [int(g[k]) for k in change]

    def shift_times(self) -> np.ndarray:
        """Every gear-shift time of the reference (where the solver restarts)."""
        return self.ref.t[np.flatnonzero(np.diff(self.gear_of_ref)) + 1]

    def run(self, t0: float, t1: float, dt_out: float | None, *, rtol: float = 1e-5, x0: np.ndarray | None = None,
            extra_times: np.ndarray | None = None,
            progress: Callable[[float], None] | None = None) -> SimulationResult:
        """Integrate [t0, t1] from ``x0`` (default :meth:`initial_state`), with outputs every dt_out
        (None: none, only the end state) and the states also at ``extra_times`` (``result.extra``).

        The solution does not depend on the output times: LSODA steps past each requested time and
        interpolates back (its dense output), and its first step is fixed (h0) instead of scaled to
        the distance to the first requested time. So a window that starts at a shift time from the
        state a longer run had there integrates exactly as that run did."""
        t_out = np.empty(0) if dt_out is None else t0 + dt_out * np.arange(int(round((t1 - t0) / dt_out)) + 1)
        t_out = t_out[t_out <= t1 + 1e-9]
        t_extra = np.empty(0) if extra_times is None else np.asarray(extra_times, float)
        t_extra = t_extra[(t_extra >= t0 - 1e-9) & (t_extra <= t1 + 1e-9)]
        wanted = np.union1d(np.round(t_out, 9), np.round(t_extra, 9))
        bounds, gears = self.segments(t0, t1)
        atol = np.full(N_STATES, 1e-6)
        atol[[0, 1, I_S]] = 1e-3
        atol[I_CAP] = 1e-2
        atol[I_E:] = 1e-2
        x = self.initial_state(t0) if x0 is None else np.array(x0, dtype=float)
        got = np.full((N_STATES, wanted.size), np.nan)
        starts: dict[float, np.ndarray] = {}
        for n, (ta, tb, gear) in enumerate(zip(bounds[:-1], bounds[1:], gears)):
            if tb - ta < 1e-9:
                continue
            starts[ta] = x.copy()
            last = n == len(gears) - 1
            # this segment's rows of `wanted`: [ta, tb) (the last segment: [ta, tb])
            lo = int(np.searchsorted(wanted, ta - 1e-9))
            hi = int(np.searchsorted(wanted, tb + 1e-9 if last else tb - 1e-9))
            inside = wanted[lo:hi]
            between = inside[(inside > ta + 1e-9) & (inside < tb - 1e-9)]
            times = np.concatenate([[ta], between, [tb]])
            # hmax: the right-hand side depends on time through the cycle (1 s samples); standing
            # still it is zero, and an unbounded step would stride over the moment the cycle pulls away
            sol, info = odeint(_kernel.rhs_odeint, x, times, args=(float(self.gear_ratios[gear]), self._D),
                               Dfun=_kernel.jacobian_odeint, rtol=rtol, atol=atol, h0=FIRST_STEP,
                               mxstep=200000, hmax=MAX_STEP, full_output=True)
            self.rhs_calls += int(info["nfe"][-1])
            self.jac_calls += int(info["nje"][-1])
            if info["message"] != "Integration successful.":
                raise RuntimeError(f"integration failed at t = {ta:g}..{tb:g} s: {info['message']}")
            rows = np.searchsorted(times, inside - 1e-9)  # each wanted time's row of sol
            got[:, lo:hi] = sol[rows].T
            x = sol[-1]
            if progress is not None:
                progress((tb - t0) / (t1 - t0))
        starts[bounds[-1]] = x.copy()
        out_rows = np.searchsorted(wanted, np.round(t_out, 9))
        states = got[:, out_rows]
        gear_out = self._gear_at(t_out, bounds, gears)
        _, outputs = self.core(t_out, states, gear_out, outputs=True) if t_out.size else (None, {})
        result = SimulationResult(t_out, states, outputs, gear_out + 1, self.rhs_calls, self.jac_calls, len(gears))
        result.extra_t = t_extra
        result.extra = got[:, np.searchsorted(wanted, np.round(t_extra, 9))]
        result.segment_states = starts
        return result

    @staticmethod
    def _gear_at(t, bounds, gears) -> np.ndarray:
        """The gear index of each time: its segment's (a bound belongs to the segment it starts)."""
        k = np.searchsorted(np.asarray(bounds[1:-1]), np.asarray(t) + 1e-9, side="right") if len(bounds) > 2 \
            else np.zeros(np.size(t), dtype=int)
        return np.asarray(gears, dtype=int)[k]


def stored_energy(car: AwdCar, states: np.ndarray) -> np.ndarray:
    """Translational + yaw + wheel kinetic energy and the coupling spring's energy [J] for states
    (N_STATES, k)."""
    vx, vy, r = states[3], states[4], states[5]
    w = states[I_W:I_W + 4]
    spring = 0.5 * car.driveline.coupling.stiffness * states[I_TW] ** 2
    return (0.5 * car.mass * (vx**2 + vy**2) + 0.5 * car.yaw_inertia * r**2
            + 0.5 * car.wheel_inertia * (w**2).sum(axis=0) + spring)


def energy_balance(car: AwdCar, result: SimulationResult) -> dict[str, float]:
    """Engine work against the change of stored energy (kinetic, and the coupling spring's) plus
    every loss (the carcass energy of the relaxed tyres is the only store left out: bounded and small)."""
    ke = stored_energy(car, result.states)
    work = float(result.energy("engine")[-1] - result.energy("engine")[0])
    losses = {n: float(result.energy(n)[-1] - result.energy(n)[0]) for n in LOSS_NAMES}
    d_ke = float(ke[-1] - ke[0])
    residual = work - d_ke - sum(losses.values())
    scale = abs(work) + float(ke[0])  # the energy that went in: engine work plus the start's kinetic energy
    return {"engine_work": work, "kinetic_change": d_ke, "losses": losses, "residual": residual,
            "relative_error": abs(residual) / max(scale, 1e-9)}
