"""Planar two-axle truck for straight-line braking: single-track body, one wheel per axle.

States: v_x, v_y (body axes, m/s), r (yaw rate, rad/s), psi (heading), X, Y (m), omega_1, omega_2
(axle wheel speeds, rad/s, >= 0), p_1, p_2 (chamber pressures, bar).

Equations (braking-regulations.md section 7; sign conventions of models/tyres.py):
    m (dv_x/dt - r v_y) = F_x1 cos(delta) - F_y1 sin(delta) + F_x2
    m (dv_y/dt + r v_x) = F_x1 sin(delta) + F_y1 cos(delta) + F_y2
    I_z dr/dt           = l_1 (F_x1 sin(delta) + F_y1 cos(delta)) - l_2 F_y2 + M_imb
    N_1 = m (g l_2 - a_x h)/L,  N_2 = m (g l_1 + a_x h)/L       (a_x from the previous step)
    J_i domega_i/dt = -F_xi r - T_bi sgn(omega_i),   omega_i >= 0;  T_bi = r G_i max(p_i - p_0, 0)
    dp_i/dt = (p_cmd,i - p_i)/tau,   p_cmd,1 = demand,  p_cmd,2 = valve(demand, static rear load)
Contact velocities in wheel axes: front u_1 = v_x cos(delta) + (v_y + l_1 r) sin(delta),
w_1 = -v_x sin(delta) + (v_y + l_1 r) cos(delta); rear u_2 = v_x, w_2 = v_y - l_2 r.
A left/right brake imbalance eps (fraction) gives the yaw moment M_imb = -eps (t/2) sum F_xi of a
two-track truck whose left brakes give (1 + eps)/2 of each axle's force; the sum runs over rolling
axles only (both wheels of a locked axle slide on friction, not on the brake torque).

Integration (hand-written because scipy's solvers cost ~50 us per step in overhead and the wheel
equations are stiff, ~1/v): fixed step dt; each wheel speed by a linearly-implicit Euler step
with the tyre's dF_x/domega (stable at any slip stiffness), clamped at omega >= 0 -- the clamp is the
lock: the brake holds the wheel while |F_x r| <= T_b; the body by semi-implicit Euler with the forces
at the new wheel speeds. The run ends when the speed is below ``v_stop`` (the remaining distance,
v_stop^2/(2 mu g) < 1 cm, is neglected).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from models.brakes import BrakeSystem, lag_step
from models.tyres import CombinedSlipTyre

G = 9.81


@dataclass(frozen=True)
class PlanarTruck:
    mass: float
    cg_x: float  # l_1: front axle to CoG, m
    cg_height: float
    wheelbase: float
    yaw_inertia: float
    tyre_radius: float
    front_tyre: CombinedSlipTyre
    rear_tyre: CombinedSlipTyre
    track: float = 2.05
    wheel_inertia_front: float = 25.0  # kg m^2 per axle (2 wheels, drums)
    wheel_inertia_rear: float = 45.0  # kg m^2 per axle (4 wheels, drums)
    g: float = G

    def __post_init__(self) -> None:
        for name in ("mass", "cg_height", "wheelbase", "yaw_inertia", "tyre_radius", "track",
                     "wheel_inertia_front", "wheel_inertia_rear"):
            if not (getattr(self, name) > 0):
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not (0 < self.cg_x < self.wheelbase):
            raise ValueError(f"cg_x must be in (0, wheelbase={self.wheelbase}), got {self.cg_x}")

    @property
    def static_rear_load(self) -> float:
        return self.mass * self.g * self.cg_x / self.wheelbase


@dataclass
class BrakingManoeuvre:
    """Driver inputs and disturbances of a straight-braking run."""

    initial_speed: float  # m/s
    demand_pressure: float  # bar
    demand_kind: str = "step"  # "step" | "ramp"
    ramp_time: float = 0.5  # s to reach demand_pressure (ramp)
    initial_yaw_rate: float = 0.0  # rad/s
    steer_pulse: float = 0.0  # rad (road wheel), from steer_pulse_start for steer_pulse_duration
    steer_pulse_start: float = 0.5
    steer_pulse_duration: float = 0.2
    steer_step: float = 0.0  # rad (road wheel), held from steer_step_time
    steer_step_time: float = 1.0
    brake_imbalance: float = 0.0  # fraction, + = more braking on the left
    t_end: float = 10.0
    dt: float = 1e-3
    output_every: int = 10
    v_stop: float = 0.3

    def demand(self, t: float) -> float:
        if self.demand_kind == "ramp" and self.ramp_time > 0:
            return self.demand_pressure * min(1.0, t / self.ramp_time)
        return self.demand_pressure

    def steer(self, t: float) -> float:
        d = 0.0
        if self.steer_pulse and self.steer_pulse_start <= t < self.steer_pulse_start + self.steer_pulse_duration:
            d += self.steer_pulse
        if self.steer_step and t >= self.steer_step_time:
            d += self.steer_step
        return d


SIGNALS = [
    ("speed", "m/s", "speed"), ("deceleration", "m/s^2", "longitudinal deceleration"),
    ("omega_front", "rad/s", "front wheel speed"), ("omega_rear", "rad/s", "rear wheel speed"),
    ("slip_front", "-", "front longitudinal slip"), ("slip_rear", "-", "rear longitudinal slip"),
    ("load_front", "N", "front axle load"), ("load_rear", "N", "rear axle load"),
    ("force_front", "N", "front braking force"), ("force_rear", "N", "rear braking force"),
    ("pressure_demand", "bar", "demanded pressure"),
    ("pressure_front", "bar", "front chamber pressure"), ("pressure_rear", "bar", "rear chamber pressure"),
    ("steer", "rad", "road-wheel steer angle"),
    ("yaw", "rad", "yaw angle"), ("yaw_rate", "rad/s", "yaw rate"),
    ("x", "m", "x position"), ("y", "m", "y position"), ("distance", "m", "distance travelled"),
    ("locked_front", "-", "front wheels locked (0/1)"), ("locked_rear", "-", "rear wheels locked (0/1)"),
]


@dataclass
class BrakingRun:
    t: np.ndarray
    signals: dict[str, np.ndarray]
    stopped: bool
    stop_time: float | None
    stopping_distance: float | None
    first_lock: dict[str, float | None] = field(default_factory=dict)  # axle -> time of first lock

    @property
    def first_locked_axle(self) -> str:
        tf, tr = self.first_lock.get("front"), self.first_lock.get("rear")
        if tf is None and tr is None:
            return "none"
        if tr is None or (tf is not None and tf < tr):
            return "front"
        if tf is None or tr < tf:
            return "rear"
        return "both"


def _wheel_step(tyre: CombinedSlipTyre, N: float, u: float, w: float, omega: float, r: float,
                Tb: float, J: float, dt: float) -> float:
    """Linearly-implicit Euler step of J domega/dt = -F_x r - T_b (omega >= 0, T_b >= 0)."""
    fx, _ = tyre.forces(N, u, w, omega * r)
    d_omega = 1e-4 * max(abs(u) / r, 1.0)
    fx2, _ = tyre.forces(N, u, w, (omega + d_omega) * r)
    k = (fx2 - fx) / d_omega  # dF_x/domega
    denom = J + dt * r * max(k, 0.0)
    new = omega + dt * (-fx * r - Tb) / denom
    return new if new > 0.0 else 0.0


def simulate_braking(truck: PlanarTruck, brakes: BrakeSystem, man: BrakingManoeuvre,
                     sensed_rear_load: float | None = None,
                     progress: Callable[[float], None] | None = None) -> BrakingRun:
    m, l1, h, L = truck.mass, truck.cg_x, truck.cg_height, truck.wheelbase
    l2 = L - l1
    g, Iz, rr = truck.g, truck.yaw_inertia, truck.tyre_radius
    J1, J2 = truck.wheel_inertia_front, truck.wheel_inertia_rear
    t1, t2 = truck.front_tyre, truck.rear_tyre
    P2s = truck.static_rear_load if sensed_rear_load is None else sensed_rear_load
    G1, G2, p0, tau = brakes.front_gain, brakes.rear_gain, brakes.threshold, brakes.time_constant
    valve = brakes.valve
    eps, half_t = man.brake_imbalance, truck.track / 2
    dt, n_out = man.dt, max(1, man.output_every)
    n_steps = int(round(man.t_end / dt))

    vx, vy, r, psi, X, Y = man.initial_speed, 0.0, man.initial_yaw_rate, 0.0, 0.0, 0.0
    om1 = om2 = vx / rr
    p1 = p2 = 0.0
    ax = 0.0
    dist = 0.0
    cos, sin, hypot = math.cos, math.sin, math.hypot
    rows: list[tuple] = []
    first_lock: dict[str, float | None] = {"front": None, "rear": None}
    stopped, stop_time = False, None

    def record(t, delta, pd, N1, N2, fx1w, fx2, s1, s2, lk1, lk2, a_now):
        rows.append((t, hypot(vx, vy), -a_now, om1, om2, s1, s2, N1, N2, -fx1w, -fx2, pd, p1, p2, delta,
                     psi, r, X, Y, dist, lk1, lk2))

    for k in range(n_steps + 1):
        t = k * dt
        delta = man.steer(t)
        pd = man.demand(t)
        # axle loads with the previous step's longitudinal acceleration
        N1 = m * (g * l2 - ax * h) / L
        N2 = m * (g * l1 + ax * h) / L
        if N1 < 0.0:
            N1 = 0.0
        if N2 < 0.0:
            N2 = 0.0
        cd, sd = cos(delta), sin(delta)
        vyf = vy + l1 * r
        u1 = vx * cd + vyf * sd
        w1 = -vx * sd + vyf * cd
        u2, w2 = vx, vy - l2 * r
        # brakes (torques at the wheel from the chamber pressures)
        Tb1 = G1 * (p1 - p0) * rr if p1 > p0 else 0.0
        Tb2 = G2 * (p2 - p0) * rr if p2 > p0 else 0.0
        # wheels (implicit), then tyre forces at the new wheel speeds
        om1 = _wheel_step(t1, N1, u1, w1, om1, rr, Tb1, J1, dt)
        om2 = _wheel_step(t2, N2, u2, w2, om2, rr, Tb2, J2, dt)
        fx1w, fy1w = t1.forces(N1, u1, w1, om1 * rr)
        fx2, fy2 = t2.forces(N2, u2, w2, om2 * rr)
        lk1 = 1.0 if om1 * rr < 0.01 * max(abs(u1), 0.1) else 0.0
        lk2 = 1.0 if om2 * rr < 0.01 * max(abs(u2), 0.1) else 0.0
        if lk1 and first_lock["front"] is None:
            first_lock["front"] = t
        if lk2 and first_lock["rear"] is None:
            first_lock["rear"] = t
        fx1 = fx1w * cd - fy1w * sd
        fy1 = fx1w * sd + fy1w * cd
        ax_new = (fx1 + fx2) / m
        ay = (fy1 + fy2) / m
        # imbalance acts through the brakes of rolling wheels only (a locked axle slides on friction)
        mz = l1 * fy1 - l2 * fy2 - eps * half_t * ((0.0 if lk1 else fx1w) + (0.0 if lk2 else fx2))
        if k % n_out == 0:
            s1 = (u1 - om1 * rr) / max(abs(u1), 0.1)
            s2 = (u2 - om2 * rr) / max(abs(u2), 0.1)
            record(t, delta, pd, N1, N2, fx1w, fx2, s1, s2, lk1, lk2, ax_new)
        speed = hypot(vx, vy)
        if speed < man.v_stop and t > 0:
            stopped, stop_time = True, t
            if k % n_out != 0:
                record(t, delta, pd, N1, N2, fx1w, fx2, 0.0, 0.0, lk1, lk2, ax_new)
            break
        # body (semi-implicit Euler)
        ax = ax_new
        vx += dt * (ax + r * vy)
        vy += dt * (ay - r * vx)
        r += dt * mz / Iz
        psi += dt * r
        cp, sp = cos(psi), sin(psi)
        X += dt * (vx * cp - vy * sp)
        Y += dt * (vx * sp + vy * cp)
        dist += dt * hypot(vx, vy)
        # pressures
        p1 = lag_step(p1, pd, dt, tau)
        p2 = lag_step(p2, valve.output(pd, P2s), dt, tau)
        if progress is not None and k % 1000 == 0:
            progress(min(1.0, t / man.t_end))

    arr = np.asarray(rows, dtype=float)
    names = [s[0] for s in SIGNALS]
    signals = {name: arr[:, i + 1] for i, name in enumerate(names)}
    return BrakingRun(t=arr[:, 0], signals=signals, stopped=stopped, stop_time=stop_time,
                      stopping_distance=dist if stopped else None, first_lock=first_lock)


# --------------------------------------------------------------------------------------------
# Linear analysis: the yaw mode of a truck whose rear axle slides (locked)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LockedRearYawMode:
    """The linearised lateral/yaw dynamics (states v_y, r) with the rear axle locked, at one speed.

    ``growth_rate`` is the unstable eigenvalue at frozen speed; ``growth_rate_braking`` adds the
    first-order (adiabatic) effect of the falling speed, i.e. the rate d ln r/dt a braking truck
    shows; ``decay_rate`` is the other (stable) eigenvalue. Stiffnesses in N/rad (K2: N per unit
    of w_2/|v|), loads in N, deceleration in m/s^2, speeds in m/s, rates in 1/s.
    """

    speed: float
    growth_rate: float
    growth_rate_braking: float
    decay_rate: float
    deceleration: float
    front_load: float
    rear_load: float
    front_cornering_stiffness: float
    rear_sliding_stiffness: float
    critical_speed: float  # below it the locked-rear truck is not divergent
    high_speed_limit: float  # growth rate as speed -> infinity: sqrt((C_1 l_1 - K_2 l_2)/I_z)


def locked_rear_yaw_mode(truck: PlanarTruck, speed: float, front_force: float) -> LockedRearYawMode:
    """Eigen-analysis of the single-track truck with the rear axle sliding (no steer, level road).

    Assumptions (the same physics as :func:`simulate_braking`, written out by hand, no simulation):
    - rear axle locked, sliding straight: F_y2 = -K_2 (v_y - l_2 r)/v with K_2 = mu_lock N_2, where
      mu_lock = ``rear_tyre.locked_force_ratio(0)`` is the tyre's force ratio at 100 % slip;
    - front axle rolling with the road braking force F_x1 = ``front_force`` (N); its lateral force
      under combined slip is F_y1 = -C_1 (v_y + l_1 r)/v with the *secant* stiffness of the
      combined-slip tyre at that braking force, C_1 = F_x1/(q_x s_py) (q_x = tan(asin(F_x1/(mu_p
      N_1))/C)/B the normalised longitudinal slip; C_1 = c_alpha N_1 when F_x1 = 0);
    - loads with the steady deceleration a = (F_x1 + mu_lock N_2)/m: N_1 = m (g l_2 + a h)/L,
      N_2 = m (g l_1 - a h)/L.
    Then, with v the speed,
        m (dv_y/dt + v r) = F_y1 + F_y2,    I_z dr/dt = l_1 F_y1 - l_2 F_y2
    and A = [[-(C_1 + K_2)/(m v), -(C_1 l_1 - K_2 l_2)/(m v) - v],
             [-(C_1 l_1 - K_2 l_2)/(I_z v), -(C_1 l_1^2 + K_2 l_2^2)/(I_z v)]],
    det A = [C_1 K_2 L^2/(m v^2) - (C_1 l_1 - K_2 l_2)]/I_z: divergent (one real eigenvalue > 0)
    for v > v_crit = L sqrt(C_1 K_2/(m (C_1 l_1 - K_2 l_2))).
    Falling speed: with the eigenvector e normalised to e_r = 1 and w the left eigenvector,
    d ln r/dt = lambda - w.(de/dv) dv/dt/(w.e), dv/dt = -a (first order in a/(v lambda)).
    """
    m, l1, h, L, Iz, g = truck.mass, truck.cg_x, truck.cg_height, truck.wheelbase, truck.yaw_inertia, truck.g
    l2 = L - l1
    ft, rt = truck.front_tyre, truck.rear_tyre
    mu_lock = rt.locked_force_ratio(0.0)
    a = (front_force + mu_lock * m * g * l1 / L) / (m * (1.0 + mu_lock * h / L))
    N1 = m * (g * l2 + a * h) / L
    N2 = m * (g * l1 - a * h) / L
    if front_force > 0.0:
        ratio = front_force / (ft.mu_peak * N1)
        if not ratio < 1.0:
            raise ValueError(f"front_force {front_force:.0f} N locks the front axle too (peak {ft.mu_peak * N1:.0f} N)")
        qx = math.tan(math.asin(ratio) / ft.C) / ft.B
        C1 = front_force / (qx * ft.slip_peak_lateral)
    else:
        C1 = ft.cornering_coefficient * N1
    K2 = mu_lock * N2
    Y = C1 * l1 - K2 * l2  # the destabilising "stiffness" term

    def matrix(v: float) -> np.ndarray:
        return np.array([[-(C1 + K2) / (m * v), -Y / (m * v) - v],
                         [-Y / (Iz * v), -(C1 * l1**2 + K2 * l2**2) / (Iz * v)]])

    def top(v: float):
        A = matrix(v)
        ev, V = np.linalg.eig(A)
        i = int(np.argmax(ev.real))
        evl, W = np.linalg.eig(A.T)
        j = int(np.argmax(evl.real))
        return ev.real, V[:, i].real / V[1, i].real, W[:, j].real

    ev, e, w = top(speed)
    dv = 1e-4 * speed
    de_dv = (top(speed + dv)[1] - top(speed - dv)[1]) / (2 * dv)
    braking = float(ev.max() - w @ (de_dv * (-a)) / (w @ e))
    v_crit = L * math.sqrt(C1 * K2 / (m * Y)) if Y > 0 else math.inf
    return LockedRearYawMode(speed=speed, growth_rate=float(ev.max()), growth_rate_braking=braking,
                             decay_rate=float(ev.min()), deceleration=a, front_load=N1, rear_load=N2,
                             front_cornering_stiffness=C1, rear_sliding_stiffness=K2, critical_speed=v_crit,
                             high_speed_limit=math.sqrt(Y / Iz) if Y > 0 else 0.0)
