"""Pitch-plane truck on axle scales: sprung mass (heave, pitch) on two axles with springs, dampers
and tyres with vertical stiffness; the whole truck accelerates at a prescribed a (forward +).

Coordinates: z_c (sprung CoG height, m), theta (pitch, + nose down), z_u1, z_u2 (axle centre heights).
Each axle hangs on a vertical slider at wheel-centre height (d = h_s - r below the sprung CoG) that
carries the horizontal force and the brake/drive reaction torque to the body (no anti-dive geometry).
Body-frame attachment (x_i, -d) with x_1 = l_1s, x_2 = -l_2s is at
    r_x,i = x_i cos(theta) - d sin(theta),   r_z,i = -x_i sin(theta) - d cos(theta)
from the CoG (exact trigonometry: pitching moves the CoG forward relative to the axles by d sin(theta)).
    m_s z_c''   = S_1 + S_2 - m_s g
    I_y theta'' = sum_i ( -r_x,i S_i + r_z,i B_i - r X_i )          (nose-down moments about the CoG)
    m_ui z_ui'' = T_i - S_i - m_ui g
S_i = S_i0 + k_i Delta_i + c_i Delta_i'  (suspension, Delta_i its compression), T_i = T_i0 + k_ti (r - z_ui)
- c_ti z_ui' (tyre = the scale reading), X_i = ground longitudinal force (a > 0: all on the driven rear
axle; a < 0: braking in proportion to the static loads), B_i = X_i - m_ui a (horizontal force on the body).

Checked against statics (tests): at steady state W_1 = m g l_2/L - m a h/L, W_2 = m g l_1/L + m a h/L
up to the *pitch effect*: the CoG moves forward by about d theta, so
    Delta W ~ (m_s g d + |sum_i x_i B_i|) theta/L,   theta ~ m a h/(k_theta - m_s g d),
    k_theta = k_1e l_1s^2 + k_2e l_2s^2
(k_ie = suspension and tyre springs in series; the x_i B_i term: the slider links rise and fall with
the pitch); :func:`PitchTruck.pitch_effect` gives this estimate. With the default springs it is below
0.5 % of every axle load for |a| <= 1.5 m/s^2 over the lab's parameter ranges;
relative to the *transfer* m a h/L it is a few per cent (it biases the height found from the scales).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

G = 9.81


@dataclass(frozen=True)
class PitchTruck:
    mass: float  # total, kg
    cg_x: float  # front axle to the total CoG, m
    cg_height: float  # total CoG height, m
    wheelbase: float
    tyre_radius: float
    unsprung_front: float = 600.0
    unsprung_rear: float = 1000.0
    spring_front: float = 1.0e6  # N/m per axle (steel leaf springs, laden-rated)
    spring_rear: float = 2.0e6
    damper_front: float = 30e3  # N s/m per axle
    damper_rear: float = 60e3
    tyre_front: float = 2.0e6  # N/m per axle (2 tyres)
    tyre_rear: float = 4.0e6  # N/m per axle (4 tyres, twin)
    tyre_damping: float = 3e3
    pitch_gyration: float = 0.3  # radius of gyration of the sprung mass / wheelbase
    g: float = G

    def __post_init__(self) -> None:
        for name in ("mass", "cg_height", "wheelbase", "tyre_radius", "spring_front", "spring_rear",
                     "tyre_front", "tyre_rear", "pitch_gyration"):
            if not (getattr(self, name) > 0):
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not (0 < self.cg_x < self.wheelbase):
            raise ValueError(f"cg_x must be in (0, wheelbase={self.wheelbase}), got {self.cg_x}")
        if not (self.sprung_mass > 0 and 0 < self.sprung_cg_x < self.wheelbase):
            raise ValueError("unsprung masses too large for this mass and CoG position")
        if not (self.sprung_cg_height > self.tyre_radius):
            raise ValueError(f"cg_height {self.cg_height} too low: the sprung CoG must be above the wheel centres")

    # -- derived ------------------------------------------------------------------------------

    @property
    def sprung_mass(self) -> float:
        return self.mass - self.unsprung_front - self.unsprung_rear

    @property
    def sprung_cg_x(self) -> float:
        return (self.mass * self.cg_x - self.unsprung_rear * self.wheelbase) / self.sprung_mass

    @property
    def sprung_cg_height(self) -> float:
        mu = self.unsprung_front + self.unsprung_rear
        return (self.mass * self.cg_height - mu * self.tyre_radius) / self.sprung_mass

    def static_loads(self, a: float = 0.0) -> tuple[float, float]:
        """Rigid-body statics: (W_1, W_2) = m g (l_2, l_1)/L -/+ m a h/L (N)."""
        m, L, h = self.mass, self.wheelbase, self.cg_height
        tr = m * a * h / L
        return m * self.g * (L - self.cg_x) / L - tr, m * self.g * self.cg_x / L + tr

    def pitch_effect(self, a: float) -> float:
        """Estimated |Delta W| (N) of the readings against rigid statics at acceleration a."""
        ms, L = self.sprung_mass, self.wheelbase
        d = self.sprung_cg_height - self.tyre_radius
        l1s = self.sprung_cg_x
        k1 = self.spring_front * self.tyre_front / (self.spring_front + self.tyre_front)
        k2 = self.spring_rear * self.tyre_rear / (self.spring_rear + self.tyre_rear)
        k_theta = k1 * l1s**2 + k2 * (L - l1s) ** 2 - ms * self.g * d
        theta = self.mass * abs(a) * self.cg_height / k_theta
        X = self.ground_forces(a)
        xs = (l1s, -(L - l1s))
        mu = (self.unsprung_front, self.unsprung_rear)
        link = abs(sum(xs[i] * (X[i] - mu[i] * a) for i in range(2)))  # the links move with the pitch
        return (ms * self.g * d + link) * theta / L

    def ground_forces(self, a: float) -> tuple[float, float]:
        m = self.mass
        if a >= 0:
            return 0.0, m * a
        w1, w2 = self.static_loads(0.0)
        return m * a * w1 / (w1 + w2), m * a * w2 / (w1 + w2)

    # -- equations ------------------------------------------------------------------------------

    def _forces(self, y: np.ndarray, a: float):
        zc, th, zu1, zu2, vzc, vth, vzu1, vzu2 = y
        ms, L, r, g = self.sprung_mass, self.wheelbase, self.tyre_radius, self.g
        hs, l1s = self.sprung_cg_height, self.sprung_cg_x
        d = hs - r
        xs = (l1s, -(L - l1s))
        S0 = (ms * g * (L - l1s) / L, ms * g * l1s / L)
        mu = (self.unsprung_front, self.unsprung_rear)
        k = (self.spring_front, self.spring_rear)
        c = (self.damper_front, self.damper_rear)
        kt = (self.tyre_front, self.tyre_rear)
        zu, vzu = (zu1, zu2), (vzu1, vzu2)
        X = self.ground_forces(a)
        cth, sth = math.cos(th), math.sin(th)
        S, T, moment = [0.0, 0.0], [0.0, 0.0], 0.0
        for i in range(2):
            rx = xs[i] * cth - d * sth
            rz = -xs[i] * sth - d * cth
            drz = (-xs[i] * cth + d * sth) * vth
            comp = (zu[i] - r) - (zc - hs) - (rz + d)
            dcomp = vzu[i] - vzc - drz
            S[i] = S0[i] + k[i] * comp + c[i] * dcomp
            T[i] = S0[i] + mu[i] * g + kt[i] * (r - zu[i]) - self.tyre_damping * vzu[i]
            B = X[i] - mu[i] * a
            moment += -rx * S[i] + rz * B - r * X[i]
        return S, T, moment

    def rhs(self, t: float, y: np.ndarray, accel) -> np.ndarray:
        a = accel(t)
        S, T, moment = self._forces(y, a)
        ms = self.sprung_mass
        Iy = ms * (self.pitch_gyration * self.wheelbase) ** 2
        return np.array([
            y[4], y[5], y[6], y[7],
            (S[0] + S[1]) / ms - self.g,
            moment / Iy,
            (T[0] - S[0]) / self.unsprung_front - self.g,
            (T[1] - S[1]) / self.unsprung_rear - self.g,
        ])

    def initial_state(self) -> np.ndarray:
        return np.array([self.sprung_cg_height, 0.0, self.tyre_radius, self.tyre_radius, 0, 0, 0, 0], dtype=float)

    def steady_state(self, a: float) -> tuple[np.ndarray, tuple[float, float]]:
        """Equilibrium at constant a: (state, (W_1, W_2)) -- the readings after the motion settled."""
        def res(q):
            y = np.concatenate([q, np.zeros(4)])
            return self.rhs(0.0, y, lambda _t: a)[4:]
        q = fsolve(res, self.initial_state()[:4], xtol=1e-13)
        y = np.concatenate([q, np.zeros(4)])
        _, T, _ = self._forces(y, a)
        return y, (T[0], T[1])

    def simulate(self, a: float, t_hold: float = 0.5, t_ramp: float = 1.0, t_settle: float = 4.0,
                 fs: float = 100.0):
        """Standstill, ramp to a, hold: (t, states, (W_1, W_2) histories)."""
        t_end = t_hold + t_ramp + t_settle

        def accel(t: float) -> float:
            if t <= t_hold:
                return 0.0
            return a * min(1.0, (t - t_hold) / t_ramp)

        t_eval = np.arange(0.0, t_end + 0.5 / fs, 1.0 / fs)
        sol = solve_ivp(self.rhs, (0.0, t_end), self.initial_state(), method="LSODA", t_eval=t_eval,
                        args=(accel,), rtol=1e-8, atol=1e-10, max_step=0.01)
        W = np.array([self._forces(sol.y[:, j], accel(t))[1] for j, t in enumerate(sol.t)])
        acc = np.array([accel(t) for t in sol.t])
        return sol.t, sol.y, W[:, 0], W[:, 1], acc
