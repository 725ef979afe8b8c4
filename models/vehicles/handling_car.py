"""A nonlinear handling car with 31 states: sprung body, four unsprung masses, wheel spin, transient
tyres, a compliant steering system with Ackermann geometry, toe and camber changing with wheel
travel, Magic Formula tyres (``models.magic_formula``, combined slip with camber) and drag.

State vector (``STATES``, SI units, body axes x forward, y left, z up; ISO signs):

====  ==========================================================================================
0-2   v_x, v_y (velocity of the car's centre of gravity), r (yaw rate)
3-4   phi, p: body roll angle (about x: + = left side up, the roll of a left turn) and roll rate
5-6   theta, q: body pitch angle (about y: + = nose down) and pitch rate
7-8   z, w: body heave (from static) and its rate
9-16  z_u, w_u of the unsprung masses FL, FR, RL, RR (vertical, from static)
17-20 omega: wheel spin speeds
21-24 kappa': transient longitudinal slip per wheel (relaxation length sigma_kappa)
25-28 alpha': transient slip angle per wheel (relaxation length sigma_alpha)
29-30 delta_s, d delta_s/dt: the steering's mean road-wheel angle behind the steering compliance
====  ==========================================================================================

Inputs: u = [delta_H] (steering-wheel angle); the drive torque (front-wheel drive, split equally)
is a parameter of the operating point (:attr:`HandlingCar.drive_torque`), found by the trim.
Position and heading are not states (they do not enter the dynamics); :func:`path` integrates them.

Equations (small body angles; the planar motion of the whole car, the sprung body's roll about a
roll axis at the roll-centre height and pitch about the ground):

- m a_x + m_s h_s dq/dt = sum F_x - F_drag,      (J_y + m_s h_s^2) dq/dt + m_s h_s a_x = M_y + m_s g h_s theta
- m a_y - m_s h' dp/dt  = sum F_y,               (J_x + m_s h'^2) dp/dt - m_s h' a_y = M_x + m_s g h' phi
  with a_x = dv_x/dt - v_y r, a_y = dv_y/dt + v_x r, h' = h_s - h_roll axis;
- J_z dr/dt = sum (x_i F_y,i - y_i F_x,i) (x_i of a force at its contact point: the front forces act
  a trail behind the axle); J_z = J_z,sprung + sum m_u (x_i^2 + y_i^2) + m_s dx_s^2;
- heave m_s dw/dt = sum F_s,i - m_s g; suspension force F_s,i = F_s0,i + k d_i + c dd_i/dt
  (+ anti-roll bar), compression d_i = z_u,i - (z + y_i phi - x_i theta);
- unsprung m_u dw_u/dt = F_z,i - F_s,i - m_u g + the roll-centre couple (each axle's lateral force
  acts on the body at the roll centre, so the axle carries F_y,axle h_rc / t as a vertical pair);
- tyre load F_z,i = F_z0,i - k_t z_u,i - c_t w_u,i (>= 0);
- wheel I_w d omega/dt = T_i - R_e F_x,i - f_r F_z,i R_e;
- transient slip sigma_k d kappa'/dt = -(V_x - omega R_e) - |V_x| kappa',
  sigma_a d alpha'/dt = V_cy - |V_x| alpha' (wheel-axis contact velocities);
- steering J_s d^2 delta_s/dt^2 = k_s (delta_H / i_s - delta_s) - c_s d delta_s/dt - sum t_f F_y,front;
- road-wheel angles: delta_i = delta_s +- Ackermann (t/(2L)) delta_s |delta_s| - s_i (toe_0 + toe gain d_i),
  camber (ISO, about x) gamma_i = phi - s_i (camber_0 + camber gain d_i), s = +1 left, -1 right.

Model variants (:func:`variant`) switch one effect off without changing an equation, so a student can
find by experiment what each adds (the phase lag against the bicycle model, say): tyre relaxation
(both relaxation lengths scaled by 1/1000: the lag sigma/v falls below 0.1 ms), steering compliance
(stiffness x 1000 and damping x sqrt(1000): the same damping ratio, the mode at ~350 Hz, compliance
steer 1/1000), roll steer (toe gains 0) and roll camber (camber stays at its static value:
gamma_i = -s_i camber_0).

The right-hand tyres are mirror images of the left ones (F_y(alpha, gamma) -> -F_y(-alpha, -gamma)),
as a car carries them, so the car is symmetric and drives straight with the wheel centred.
Simplifications, said once: drag acts at ground level (no pitch moment); anti-dive/-squat and the
unsprung masses' own lateral inertia couple are left out; the trail is a constant (mechanical plus
pneumatic, the tyre's aligning moment is not modelled otherwise); the sprung centre of gravity
shifts the total one only along x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from types import SimpleNamespace

import numpy as np
from scipy.integrate import odeint

from models.linear import Linearisation, TrimResult, linearise, trim
from models.magic_formula import MagicFormulaTyre
from models.vehicles import handling_kernel as kernel

G = 9.81
WHEELS = ("fl", "fr", "rl", "rr")
STATES = (["vx", "vy", "yaw_rate_state", "roll", "roll_rate", "pitch", "pitch_rate", "heave", "heave_rate"]
          + [f"z_u_{w}" for w in WHEELS] + [f"w_u_{w}" for w in WHEELS] + [f"omega_{w}" for w in WHEELS]
          + [f"kappa_{w}" for w in WHEELS] + [f"alpha_{w}" for w in WHEELS] + ["steer", "steer_rate"])
N_STATES = len(STATES)
IX = {n: i for i, n in enumerate(STATES)}
SIDE = np.array([[1.0], [-1.0], [1.0], [-1.0]])  # +1 left, -1 right (a column: wheels x samples)
FRONT = np.array([True, True, False, False])


@dataclass(frozen=True)
class CarParameters:
    """A small compact car (front-wheel drive). Lengths in m, masses in kg, SI throughout."""

    wheelbase: float = 2.55
    sprung_cg_to_front: float = 1.00  # f_s, the sprung body's CG behind the front axle
    sprung_mass: float = 1100.0
    unsprung_mass_front: float = 40.0  # per wheel (wheel, brake, upright, half the links)
    unsprung_mass_rear: float = 35.0
    track_front: float = 1.48
    track_rear: float = 1.46
    sprung_cg_height: float = 0.55
    roll_centre_front: float = 0.05
    roll_centre_rear: float = 0.10
    sprung_roll_inertia: float = 450.0  # J_x about the sprung CG
    sprung_pitch_inertia: float = 1800.0  # J_y
    sprung_yaw_inertia: float = 1700.0  # J_z
    spring_front: float = 28e3  # N/m at the wheel
    spring_rear: float = 22e3
    damper_front: float = 2.6e3  # N s/m at the wheel
    damper_rear: float = 2.3e3
    anti_roll_front: float = 18e3  # N m/rad roll stiffness of the bar
    anti_roll_rear: float = 6e3
    tyre_vertical_stiffness: float = 200e3
    tyre_vertical_damping: float = 150.0
    rolling_radius: float = 0.30
    wheel_spin_inertia: float = 1.0
    steering_ratio: float = 16.0
    # the steering's compliance, inertia and damping are assumptions (no published set found for a
    # car of this class); what they imply: a steering mode at 11 Hz with damping ratio 0.46, a
    # time constant c/k = 13 ms behind the compliance (about 8 ms of the yaw response's lag at
    # 30 m/s) and 1.6 deg of road-wheel compliance steer per g of front-axle force through the trail
    steering_stiffness: float = 12e3  # N m/rad, referred to the road-wheel angle
    steering_inertia: float = 2.5  # kg m^2 about the kingpins, both wheels
    steering_damping: float = 160.0  # N m s/rad
    trail_front: float = 0.045  # m, mechanical + pneumatic
    trail_rear: float = 0.02
    ackermann: float = 0.5  # fraction of full Ackermann geometry
    toe_front: float = math.radians(0.05)  # static toe-in per wheel
    toe_rear: float = math.radians(0.15)
    toe_gain_front: float = -0.02  # rad of toe-in per m of compression (front: toe-out in bump)
    toe_gain_rear: float = 0.06  # rear: toe-in in bump (roll understeer)
    camber_front: float = math.radians(-0.8)  # static, automotive sign (- = top inward)
    camber_rear: float = math.radians(-1.2)
    camber_gain_front: float = -0.4  # rad per m of compression (more negative in bump)
    camber_gain_rear: float = -0.3
    drag_area: float = 0.68  # c_d A [m^2]
    air_density: float = 1.2
    cornering_scale_front: float = 1.0  # multiplies the tyre's PKY1 on the front axle
    cornering_scale_rear: float = 1.0
    road_mu: float = 1.0  # friction scale (lambda_mu)
    # model variants (see :func:`variant`): the same equations with one effect scaled away
    relaxation_scale: float = 1.0  # multiplies both relaxation lengths (sigma_alpha, sigma_kappa)
    roll_camber: float = 1.0  # 1: the wheels camber with the body's roll and the wheel travel; 0: static camber
    tyre: MagicFormulaTyre = field(default_factory=MagicFormulaTyre.pacejka_205_60r15)

    # -- derived ------------------------------------------------------------------------------

    @property
    def mass(self) -> float:
        return self.sprung_mass + 2 * (self.unsprung_mass_front + self.unsprung_mass_rear)

    @property
    def cg_to_front(self) -> float:
        """f of the whole car (sprung body plus unsprung masses at the axles)."""
        return (self.sprung_mass * self.sprung_cg_to_front + 2 * self.unsprung_mass_rear * self.wheelbase) / self.mass

    @property
    def cg_to_rear(self) -> float:
        return self.wheelbase - self.cg_to_front

    @property
    def unsprung_yaw_inertia(self) -> float:
        """sum m_u (x_i^2 + y_i^2) about the car's CG: the unsprung parts' share of J_z."""
        f, b = self.cg_to_front, self.cg_to_rear
        return (2 * self.unsprung_mass_front * (f**2 + (self.track_front / 2) ** 2)
                + 2 * self.unsprung_mass_rear * (b**2 + (self.track_rear / 2) ** 2))

    @property
    def yaw_inertia(self) -> float:
        dx = self.sprung_cg_to_front - self.cg_to_front
        return self.sprung_yaw_inertia + self.unsprung_yaw_inertia + self.sprung_mass * dx**2


# MF 5.2 lateral relaxation length (MF-Tyre 5.2, as restated in shared/reference/vehicle-models.md
# section 2.3): sigma_alpha = PTY1 R0 sin(2 atan(Fz / (PTY2 Fz0))), so it grows with load and peaks at
# PTY2 Fz0. PTY1 2.1439, PTY2 1.9829 are the values of the TNO MF-Tyre 5.2 sample passenger-car tyre
# (205/60R15-class, file MagicFormula52_Parameters.tir distributed with MFeval), the one published
# relaxation-length set for a car tyre of this size; Table A3.1 of the book (our force coefficients)
# gives none, and the MF 6.1 route |Ky/C_Fy| rests on a placeholder carcass stiffness (100 kN/m).
# For this car: 0.51 m front, 0.38 m rear at the static loads (0.43/0.32 m from |Ky/C_Fy|), inside the
# 0.3-1 m Pacejka gives for passenger-car tyres.
PTY1, PTY2 = 2.1439, 1.9829
SIGMA_ALPHA_MIN = 0.05  # m: a floor for an unloaded (lifted) wheel, where the formula gives 0


# An effect switched "off" by a variant is scaled by this (stiffness up, lag down): far enough that it
# leaves no trace below the lab's 2000 rad/s, near enough to keep the linearisation well conditioned.
VARIANT_FACTOR = 1000.0
VARIANT_EFFECTS = ("tyre_relaxation", "steering_compliance", "roll_steer", "roll_camber")


def variant(p: CarParameters, off: tuple[str, ...] | frozenset[str] = ()) -> CarParameters:
    """The car with the named effects (of :data:`VARIANT_EFFECTS`) switched off; see the module docstring."""
    unknown = set(off) - set(VARIANT_EFFECTS)
    if unknown:
        raise ValueError(f"unknown model effects {sorted(unknown)}; known: {list(VARIANT_EFFECTS)}")
    changes: dict = {}
    if "tyre_relaxation" in off:
        changes["relaxation_scale"] = p.relaxation_scale / VARIANT_FACTOR
    if "steering_compliance" in off:
        changes["steering_stiffness"] = p.steering_stiffness * VARIANT_FACTOR
        changes["steering_damping"] = p.steering_damping * math.sqrt(VARIANT_FACTOR)
    if "roll_steer" in off:
        changes["toe_gain_front"] = changes["toe_gain_rear"] = 0.0
    if "roll_camber" in off:
        changes["roll_camber"] = 0.0
    return replace(p, **changes)


def lateral_relaxation_length(Fz, R0: float, Fz0: float):
    return np.maximum(PTY1 * R0 * np.sin(2.0 * np.arctan(np.maximum(Fz, 0.0) / (PTY2 * Fz0))), SIGMA_ALPHA_MIN)


class HandlingCar:
    """The car's right-hand side ``rhs(x, u)`` and outputs at one drive torque and road friction."""

    def __init__(self, p: CarParameters, drive_torque: float = 0.0):
        self.p = p
        self.drive_torque = float(drive_torque)
        f, b, L = p.cg_to_front, p.cg_to_rear, p.wheelbase
        fs = p.sprung_cg_to_front

        def col(values) -> np.ndarray:  # per-wheel constants as columns: they broadcast over samples
            return np.array(values, dtype=float).reshape(4, 1)

        self.x_pos = col([f, f, -b, -b])  # wheel positions from the car's CG
        self.y_pos = col([p.track_front / 2, -p.track_front / 2, p.track_rear / 2, -p.track_rear / 2])
        self.x_sprung = col([fs, fs, fs - L, fs - L])  # from the sprung CG (pitch arms)
        self.track = col([p.track_front, p.track_front, p.track_rear, p.track_rear])
        self.m_u = col([p.unsprung_mass_front] * 2 + [p.unsprung_mass_rear] * 2)
        self.k_s = col([p.spring_front] * 2 + [p.spring_rear] * 2)
        self.c_s = col([p.damper_front] * 2 + [p.damper_rear] * 2)
        self.h_rc = col([p.roll_centre_front] * 2 + [p.roll_centre_rear] * 2)
        self.trail = col([p.trail_front] * 2 + [p.trail_rear] * 2)
        self.x_force = self.x_pos - self.trail  # the tyre forces act a trail behind the wheel centre
        self.toe0 = col([p.toe_front] * 2 + [p.toe_rear] * 2)
        self.toe_gain = col([p.toe_gain_front] * 2 + [p.toe_gain_rear] * 2)
        self.camber0 = col([p.camber_front] * 2 + [p.camber_rear] * 2)
        self.camber_gain = col([p.camber_gain_front] * 2 + [p.camber_gain_rear] * 2)
        self.drive_split = col([0.5, 0.5, 0.0, 0.0])  # front-wheel drive, open differential
        # static corner loads of the sprung body, and the tyre loads
        self.F_s0 = p.sprung_mass * G * col([(L - fs) / L] * 2 + [fs / L] * 2) / 2
        self.F_z0 = self.F_s0 + self.m_u * G
        # roll axis height at the sprung CG
        self.h_roll = p.roll_centre_front + (p.roll_centre_rear - p.roll_centre_front) * fs / L
        self.h_arm = p.sprung_cg_height - self.h_roll
        tyre = p.tyre
        # one call for all four wheels: PKY1 as a per-wheel array (the MF module's arithmetic
        # broadcasts over its coefficients as over its slips), front and rear scaled apart
        scale = np.array([p.cornering_scale_front] * 2 + [p.cornering_scale_rear] * 2).reshape(4, 1)
        self.tyres = replace(tyre, pky1=tyre.pky1 * scale)
        # longitudinal relaxation at the static loads (MF 6.1 |Kx/C_Fx|): in a steady state the
        # slip-rate numerators vanish, so load dependence would not enter the linearisation
        sig_k, _ = self.tyres.relaxation_lengths(self.F_z0)
        self.sigma_kappa = np.maximum(sig_k, 0.02) * p.relaxation_scale
        self.sigma_alpha = self.relaxation_length(self.F_z0)  # static; the RHS uses Fz
        self.m = p.mass
        self.Jz = p.yaw_inertia
        self.mu = p.road_mu

    # -- geometry -----------------------------------------------------------------------------

    def wheel_angles(self, steer: np.ndarray, d: np.ndarray) -> np.ndarray:
        p = self.p
        ack = p.ackermann * p.track_front / (2 * p.wheelbase) * steer * np.abs(steer)
        zero = np.zeros_like(steer)
        delta = np.array([steer + ack, steer - ack, zero, zero])
        return delta - SIDE * (self.toe0 + self.toe_gain * d)

    def cambers(self, roll: float, d: np.ndarray) -> np.ndarray:
        return self.p.roll_camber * (roll - SIDE * self.camber_gain * d) - SIDE * self.camber0

    def relaxation_length(self, Fz) -> np.ndarray:
        return lateral_relaxation_length(Fz, self.p.tyre.R0, self.p.tyre.Fz0) * self.p.relaxation_scale

    # -- the right-hand side ------------------------------------------------------------------

    def evaluate(self, x: np.ndarray, u: np.ndarray, details: bool = True) -> tuple[np.ndarray, dict]:
        """dx/dt and the tyre/suspension details at one state (N_STATES,) or at k states at once
        (N_STATES, k) with inputs (1,) or (1, k): the vectorised form serves implicit solvers and
        finite-difference Jacobians, one call for every column."""
        single = np.ndim(x) == 1
        x = np.asarray(x, dtype=float).reshape(N_STATES, -1)
        u = np.asarray(u, dtype=float).reshape(1, -1)
        p = self.p
        vx, vy, r, phi, pr, th, q, z, w = x[:9]
        z_u, w_u, omega, kap, alp = x[9:13], x[13:17], x[17:21], x[21:25], x[25:29]
        steer, steer_rate = x[29], x[30]
        delta_H = u[0]

        # suspension
        z_b = z + self.y_pos * phi - self.x_sprung * th
        zd_b = w + self.y_pos * pr - self.x_sprung * q
        d = z_u - z_b
        dd = w_u - zd_b
        F_s = self.F_s0 + self.k_s * d + self.c_s * dd
        arb_f = p.anti_roll_front * (d[0] - d[1]) / p.track_front**2
        arb_r = p.anti_roll_rear * (d[2] - d[3]) / p.track_rear**2
        F_s = F_s + np.array([arb_f, -arb_f, arb_r, -arb_r])
        Fz = np.maximum(self.F_z0 - p.tyre_vertical_stiffness * z_u - p.tyre_vertical_damping * w_u, 0.0)

        # tyres: angles, contact velocities, forces
        delta = self.wheel_angles(steer, d)
        gamma = self.cambers(phi, d)
        vxw_b = vx - r * self.y_pos
        vyw_b = vy + r * self.x_pos
        c, s = np.cos(delta), np.sin(delta)
        Vx = vxw_b * c + vyw_b * s
        Vy = -vxw_b * s + vyw_b * c
        Re = p.rolling_radius
        # right tyres mirrored: evaluate them at (-alpha, -gamma) and flip Fy
        a_eval = SIDE * alp
        g_eval = SIDE * gamma
        Fx_t, Fy_t = self.tyres.forces(kap, a_eval, Fz, g_eval, self.mu)
        Fy_t = Fy_t * SIDE
        Fx_b = Fx_t * c - Fy_t * s
        Fy_b = Fx_t * s + Fy_t * c

        # transient slip (relaxation)
        aVx = np.abs(Vx)
        dkap = (-(Vx - omega * Re) - aVx * kap) / self.sigma_kappa
        # the lateral relaxation length grows with the tyre's load (at the instantaneous load: a
        # lightly loaded inner tyre builds its force over a shorter distance than the outer one)
        dalp = (Vy - aVx * alp) / self.relaxation_length(Fz)

        # wheels: front-wheel drive, torque split equally
        T = self.drive_split * self.drive_torque
        f_r = p.tyre.qsy1
        domega = (T - Re * Fx_t - f_r * Fz * Re * np.tanh(omega / 0.5)) / p.wheel_spin_inertia

        # body: planar + pitch + roll
        drag = 0.5 * p.air_density * p.drag_area * vx * np.abs(vx)
        FX = Fx_b.sum(axis=0) - drag
        FY = Fy_b.sum(axis=0)
        MZ = (self.x_force * Fy_b - self.y_pos * Fx_b).sum(axis=0)
        ms, hs, ha = p.sprung_mass, p.sprung_cg_height, self.h_arm
        MY = -(self.x_sprung * F_s).sum(axis=0) + ms * G * hs * th
        MX = (self.y_pos * F_s).sum(axis=0) + ms * G * ha * phi
        Jy = p.sprung_pitch_inertia + ms * hs**2
        Jx = p.sprung_roll_inertia + ms * ha**2
        m = self.m
        # [m, ms hs; ms hs, Jy] [a_x, dq] = [FX, MY]
        det = m * Jy - (ms * hs) ** 2
        a_x = (Jy * FX - ms * hs * MY) / det
        dq = (m * MY - ms * hs * FX) / det
        # [m, -ms ha; -ms ha, Jx] [a_y, dp] = [FY, MX]
        det = m * Jx - (ms * ha) ** 2
        a_y = (Jx * FY + ms * ha * MX) / det
        dp = (m * MX + ms * ha * FY) / det
        dvx = a_x + vy * r
        dvy = a_y - vx * r
        dr = MZ / self.Jz
        dw = (F_s.sum(axis=0) - ms * G) / ms

        # unsprung: roll-centre couple of each axle's lateral force (outer wheel loaded)
        Fy_front, Fy_rear = Fy_b[0] + Fy_b[1], Fy_b[2] + Fy_b[3]
        couple = np.array([Fy_front, Fy_front, Fy_rear, Fy_rear]) * self.h_rc / self.track * SIDE
        dw_u = (Fz - F_s - self.m_u * G + couple) / self.m_u

        # steering: compliance between the steering wheel and the road wheels, aligning torque
        M_align = -(self.trail[:2] * Fy_t[:2]).sum(axis=0)
        dsteer_rate = (p.steering_stiffness * (delta_H / p.steering_ratio - steer) - p.steering_damping * steer_rate
                       + M_align) / p.steering_inertia

        dx = np.empty_like(x)
        dx[:9] = [dvx, dvy, dr, pr, dp, q, dq, w, dw]
        dx[9:13] = w_u
        dx[13:17] = dw_u
        dx[17:21] = domega
        dx[21:25] = dkap
        dx[25:29] = dalp
        dx[29] = steer_rate
        dx[30] = dsteer_rate
        if not details:  # the solvers' path: no per-wheel details to pack
            return (dx[:, 0] if single else dx), {}
        info = {"Fz": Fz, "Fx": Fx_t, "Fy": Fy_t, "Fy_body": Fy_b, "delta": delta, "gamma": gamma, "a_x": a_x,
                "a_y": a_y, "suspension_force": F_s, "compression": d, "drag": drag}
        if single:
            return dx[:, 0], {k: (v[..., 0] if np.ndim(v) == 2 else float(v[0])) for k, v in info.items()}
        return dx, info

    def rhs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return self.evaluate(x, u, details=False)[0]

    def outputs(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """[yaw rate, lateral acceleration (dv_y/dt + v_x r), lateral velocity]."""
        dx = self.rhs(x, u)
        return np.array([x[2], dx[1] + x[0] * x[2], x[1]])


OUTPUTS = ["yaw_rate", "lateral_acceleration", "lateral_velocity"]
INPUTS = ["steering_wheel_angle"]


def initial_guess(p: CarParameters, speed: float) -> np.ndarray:
    x = np.zeros(N_STATES)
    x[0] = speed
    x[17:21] = speed / p.rolling_radius
    return x


@dataclass
class OperatingPoint:
    car: HandlingCar
    x: np.ndarray
    u: np.ndarray
    trim: TrimResult

    @property
    def info(self) -> dict:
        return self.car.evaluate(self.x, self.u)[1]


def trim_car(p: CarParameters, speed: float, steering_wheel_angle: float = 0.0,
             guess: OperatingPoint | None = None) -> OperatingPoint:
    """The steady state at forward speed ``speed`` and a constant steering-wheel angle.

    Unknowns: every state except v_x (held at ``speed``) and the drive torque; equations: every
    state derivative. The residual is max |dx/dt| (reported as ``trim.residual``).
    """
    if not speed > 0:
        raise ValueError("speed must be positive")
    u = np.array([float(steering_wheel_angle)])
    if guess is not None:
        x0 = guess.x.copy()
        x0[0] = speed
        T0 = guess.car.drive_torque
    else:
        x0 = initial_guess(p, speed)
        drag = 0.5 * p.air_density * p.drag_area * speed**2
        T0 = (drag + p.tyre.qsy1 * p.mass * G) * p.rolling_radius
    free = np.array([i for i in range(N_STATES) if i != 0])
    car = HandlingCar(p, T0)

    def f_aug(zz: np.ndarray, _u: np.ndarray) -> np.ndarray:
        # unknowns: the free states and the drive torque; one point (n,) or columns (n, k)
        x = np.repeat(x0[:, None], 1 if zz.ndim == 1 else zz.shape[1], axis=1)
        x[free] = zz[:-1].reshape(free.size, -1)
        car.drive_torque = zz[-1]
        out = car.rhs(x, u)
        return out[:, 0] if zz.ndim == 1 else out

    z0 = np.concatenate([x0[free], [T0]])
    scale = np.concatenate([np.maximum(np.abs(z0[:-1]), 1e-3), [max(abs(T0), 10.0)]])
    tr = trim(f_aug, z0, u, scale=scale, tol=1e-8, vectorized=True)
    x = x0.copy()
    x[free] = tr.x[:-1]
    car.drive_torque = float(tr.x[-1])
    res = float(np.max(np.abs(car.rhs(x, u))))
    return OperatingPoint(car=car, x=x, u=u, trim=TrimResult(x=x, u=u, residual=res, success=res <= 1e-8,
                                                             message=tr.message))


def linearise_car(op: OperatingPoint) -> Linearisation:
    """A, B, C, D about the operating point: input the steering-wheel angle, outputs yaw rate,
    lateral acceleration and lateral velocity (drive torque held at its trim value)."""
    typical = np.maximum(np.abs(op.x), 1e-3)
    return linearise(op.car.rhs, op.car.outputs, op.x, op.u, STATES, INPUTS, OUTPUTS, x_typical=typical,
                     u_typical=np.array([0.01]), rel_step=1e-5, vectorized=True)


# --------------------------------------------------------------------------------------------
# Time responses
# --------------------------------------------------------------------------------------------


@dataclass
class TimeResponse:
    t: np.ndarray
    x: np.ndarray  # (N_STATES, n)
    steering_wheel_angle: np.ndarray
    info: dict  # per-sample arrays: Fz (4, n), Fy, delta, gamma, a_y ...
    path: dict  # x, y, heading over time


def simulate(op: OperatingPoint, steering: callable, t_end: float, n_out: int = 501,
             road_mu: float | None = None, drive_torque: float | None = None, progress=None) -> TimeResponse:
    """Integrate from the operating point with the steering-wheel angle ``steering(t)`` [rad].

    LSODA with the compiled right-hand side and Jacobian (``handling_kernel``): the wheel-spin /
    longitudinal-relaxation and wheel-hop modes (|lambda| ~ 190 1/s) hold an explicit method to
    ~0.017 s steps (about 2500 RHS calls for 5 s); the stiff method needs a few hundred.
    """
    p = op.car.p if road_mu is None else replace(op.car.p, road_mu=road_mu)
    car = HandlingCar(p, op.car.drive_torque if drive_torque is None else drive_torque)
    D = kernel.pack(car)  # the solver calls the compiled twin of car.rhs (same equations, tested)
    t_eval = np.linspace(0.0, t_end, n_out)
    last = [0.0]

    def f(t, x):
        if progress is not None and t - last[0] > 0.05 * t_end:
            last[0] = t
            progress(min(0.95, t / t_end))
        return kernel.rhs(x, steering(t), D)

    typical = np.maximum(np.abs(op.x), 1e-3)

    def jac(x, t):
        # central differences with per-state steps: a difference scheme blind to the states' scales
        # (omega ~ 100, z_u ~ 1e-4) needed ~10 times as many Jacobians
        return kernel.jacobian(x, steering(t), D, typical)

    # LSODA (odeint): it switches between Adams (on ice, where the tyres no longer make the problem
    # stiff) and BDF (on grip) by itself, and its step loop runs in compiled code: scipy's BDF,
    # written in Python, spent 0.13 s CPU on its own bookkeeping for a 5 s step steer, LSODA 0.015 s
    y, out = odeint(lambda x, t: f(t, x), op.x, t_eval, Dfun=jac, rtol=1e-6, atol=1e-8, hmax=0.05, mxstep=20000,
                    full_output=True)
    if out["message"] != "Integration successful.":
        raise RuntimeError(f"integration failed: {out['message']}")
    sol = SimpleNamespace(t=t_eval, y=y.T)
    sw = np.array([steering(t) for t in sol.t])
    keys = ("Fz", "Fy", "Fx", "delta", "gamma")
    dx, inf = car.evaluate(sol.y, sw[None, :])  # every sample in one vectorised call
    info = {k: inf[k] for k in keys}
    info["a_y"] = dx[1] + sol.y[0] * sol.y[2]
    return TimeResponse(t=sol.t, x=sol.y, steering_wheel_angle=sw, info=info, path=path(sol.t, sol.y))


def path(t: np.ndarray, x: np.ndarray) -> dict:
    """Heading and position in road axes, integrated from the body velocities (trapezoidal rule)."""
    from scipy.integrate import cumulative_trapezoid

    heading = cumulative_trapezoid(x[2], t, initial=0.0)
    vx_road = x[0] * np.cos(heading) - x[1] * np.sin(heading)
    vy_road = x[0] * np.sin(heading) + x[1] * np.cos(heading)
    return {"heading": heading, "x": cumulative_trapezoid(vx_road, t, initial=0.0),
            "y": cumulative_trapezoid(vy_road, t, initial=0.0)}
