"""Driveline components of a front-engined car with torque-on-demand four-wheel drive:
engine (torque limit over speed), gearbox (ratios, efficiency, shift schedule), open differential
(ratio, efficiency), and the controllable coupling between the front and rear propshafts.

Each component is a few equations on numpy arrays (so a vehicle model can evaluate it for many
states at once), with its power loss given in closed form; the vehicle model integrates the losses.

Torque flow (paper section 4, reference vehicle-models.md section 6):

    engine -> gearbox (i_g, eta_g) -> final drive = front open differential (i_f, eta_f)
        carrier -> front wheels (equal halves)
        carrier -> power take-off (ratio i_r) -> front propshaft -> COUPLING -> rear propshaft
              -> rear open differential (i_r, eta_r) -> rear wheels (equal halves)

The power take-off has the rear differential's ratio, so with equal front and rear wheel speeds
the two propshafts turn at the same speed and the coupling does not slip.

Sign conventions: speeds positive rolling forward; a torque is positive when it drives forward;
the coupling torque is positive when it passes torque from the front propshaft to the rear one
(which it does when the front shaft is faster: the speed difference dw = w_front - w_rear > 0).
Efficiencies act in the direction of power flow: out = eta * in when power flows from input to
output, out = in / eta when it flows back (the loss is then still >= 0), blended over 10 W.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.jit import njit_cached

OFF, ON_DEMAND, LOCKED, ACTIVE = "off", "on-demand", "locked", "active"
COUPLING_MODES = (OFF, ON_DEMAND, LOCKED, ACTIVE)


POWER_SCALE = 10.0  # W: the power over which a stage's efficiency turns from forward to backward


def efficiency_factor(power_in, efficiency: float):
    """eta**tanh(P/P_s): eta for power flowing forward, 1/eta backward, smooth in between.

    A hard switch on the sign of the power jumps whenever a shaft that carries torque passes
    through zero speed (every stop), and a stiff solver cannot step over such jumps. The loss
    P (1 - eta**tanh(P/P_s)) stays >= 0 for either sign of P."""
    return efficiency ** np.tanh(np.asarray(power_in) / POWER_SCALE)


def efficiency_output(torque_in, speed_in, ratio: float, efficiency: float):
    """Output torque of a gear stage with efficiency, given input torque and speed.

    Power flowing forward (T_in w_in >> P_s): T_out = eta i T_in; backward: T_out = i T_in / eta
    (blended smoothly over |P| ~ P_s = 10 W, see :func:`efficiency_factor`)."""
    return efficiency_factor(np.asarray(torque_in) * np.asarray(speed_in), efficiency) * ratio * torque_in


@dataclass(frozen=True)
class Engine:
    """Full-load torque over engine speed (linear between the points) and the idle speed.

    The engine here is a torque source: its inertia is left out, so a gear change is an ideal
    ratio change with no energy lost or stored. Below idle a launch clutch slips (the vehicle model
    books its loss); a closed throttle gives zero torque (no engine braking: the brakes do it)."""

    speeds: tuple[float, ...] = (0.0, 105.0, 160.0, 250.0, 420.0, 630.0, 700.0)  # rad/s
    torques: tuple[float, ...] = (150.0, 180.0, 230.0, 250.0, 250.0, 200.0, 0.0)  # N*m
    idle_speed: float = 85.0  # rad/s (about 800 rpm)

    def max_torque(self, speed):
        return np.interp(speed, self.speeds, self.torques)

    def scaled(self, factor: float) -> "Engine":
        return Engine(self.speeds, tuple(factor * t for t in self.torques), self.idle_speed)


@njit_cached
def _shift_schedule(speed, up, down):
    """The hysteresis loop of :meth:`Gearbox.schedule`, compiled: it runs over every sample of a
    cycle's reference (10^5 for 18 min), ~0.1 s in Python. A state machine, so no numpy form."""
    gear = np.zeros(speed.size, dtype=np.int64)
    g = 0
    top = up.size
    for k in range(speed.size):
        v = speed[k]
        while g < top and v > up[g]:
            g += 1
        while g > 0 and v < down[g - 1]:
            g -= 1
        gear[k] = g
    return gear


@dataclass(frozen=True)
class Gearbox:
    """Fixed ratios with one efficiency; a speed-based shift schedule with hysteresis."""

    ratios: tuple[float, ...] = (3.58, 2.02, 1.35, 1.03, 0.81)
    efficiency: float = 0.96
    upshift_speeds: tuple[float, ...] = (4.5, 8.5, 12.5, 16.5)  # m/s: shift from gear k+1 to k+2 above
    downshift_speeds: tuple[float, ...] = (3.0, 6.5, 10.0, 14.0)  # m/s: shift from gear k+2 to k+1 below

    def __post_init__(self) -> None:
        n = len(self.ratios) - 1
        if len(self.upshift_speeds) != n or len(self.downshift_speeds) != n:
            raise ValueError(f"{len(self.ratios)} gears need {n} upshift and {n} downshift speeds")
        if any(d >= u for d, u in zip(self.downshift_speeds, self.upshift_speeds)):
            raise ValueError("each downshift speed must be below its upshift speed (hysteresis)")
        if not 0 < self.efficiency <= 1:
            raise ValueError("gearbox efficiency must be in (0, 1]")

    def schedule(self, speed: np.ndarray) -> np.ndarray:
        """Gear index (0 = first) for a speed trace, with hysteresis, starting in first gear."""
        return _shift_schedule(np.asarray(speed, dtype=float), np.asarray(self.upshift_speeds, dtype=float),
                               np.asarray(self.downshift_speeds, dtype=float))

    def output_torque(self, torque_in, speed_in, gear: int):
        return efficiency_output(torque_in, speed_in, self.ratios[gear], self.efficiency)


@dataclass(frozen=True)
class OpenDifferential:
    """An open (free) differential with ratio i from the input shaft to the carrier and efficiency.

        w_carrier = (w_left + w_right) / 2,   w_in = i w_carrier,
        T_left = T_right = T_out / 2,          T_out = eta i T_in (power in) or i T_in / eta (power back).

    Its loss is P = T_in w_in - T_out w_carrier >= 0, which with equal wheel speeds is (1 - eta) of
    the power through it. (A real open differential also has a small friction torque between the
    side gears; it is left out, so the split is exactly equal at any wheel speeds.)"""

    ratio: float
    efficiency: float = 0.97

    def input_speed(self, w_left, w_right):
        return self.ratio * 0.5 * (np.asarray(w_left) + np.asarray(w_right))

    def split(self, torque_in, w_left, w_right):
        """(T_left, T_right, w_in, P_loss) for an input torque and the two wheel speeds."""
        w_in = self.input_speed(w_left, w_right)
        t_out = efficiency_output(torque_in, w_in, self.ratio, self.efficiency)
        half = 0.5 * t_out
        loss = torque_in * w_in - t_out * 0.5 * (np.asarray(w_left) + np.asarray(w_right))
        return half, half, w_in, loss


MODE_CODES = {OFF: 0.0, ON_DEMAND: 1.0, LOCKED: 2.0, ACTIVE: 3.0}  # the modes as floats for the compiled kernel
OFF_CODE, ON_DEMAND_CODE, LOCKED_CODE, ACTIVE_CODE = (MODE_CODES[OFF], MODE_CODES[ON_DEMAND], MODE_CODES[LOCKED],
                                                      MODE_CODES[ACTIVE])


@dataclass(frozen=True)
class Coupling:
    """The torque-on-demand coupling (a wet multi-plate clutch) between the two propshafts.

    The plates are a friction element in series with the torsional compliance of the shafts to them
    (stiffness k_t, damping d_t; twist theta): with the slip speed dw = w_front - w_rear,
        trial torque   T* = k_t theta + d_t dw
        stuck (|T*| <= C): T = T*, the plates do not slip, d theta/dt = dw
        slipping:          T = C sgn(T*), the plates slip at v_s = (T* - T)/d_t (same sign as T),
                           d theta/dt = dw - v_s
    (:func:`coupling_element`). Its loss is the plates' friction T v_s plus the damper's
    d_t (d theta/dt)^2, both >= 0 at every instant, stuck or slipping; the spring's energy
    k_t theta^2 / 2 is stored, not lost. The capacity C:
        off:        C = 0                                         (front-wheel drive)
        locked:     C = capacity                                  (the plates fully clamped)
        on demand:  tau dC/dt = C_law - C,
                    C_law = min(capacity, preload + gain max(|dw| - threshold, 0)^exponent)
                    (:func:`coupling_law`). Two designs in one law: a speed-sensing pump (Haldex
                    generations 1-3: the slip drives a pump whose flow ~ |dw| passes a throttle,
                    pressure ~ flow^2: exponent 2, threshold 0, the plate spring's preload) and
                    the electronically controlled, pre-pressurised coupling (generation 4, the
                    defaults: a valve sets the clamp from the slip beyond a slip band, exponent 1);
                    the pressure needs the time tau to build up.
        active:     as on demand, plus a command the controller adds before any slip
                    (:func:`active_command`, the paper's "controllable torque clutch"): a pre-load
                    on throttle at pull-away (a share of the front axle's torque, fading out by
                    ``active_fade_speed``) and a yaw-rate-error term when the car understeers
                    (yaw rate below v kappa of the route): tau dC/dt = C_law + command - C.
    """

    mode: str = ON_DEMAND
    capacity: float = 1200.0  # N*m at the coupling (max clamp pressure)
    # defaults: an electronically controlled, pre-pressurised coupling (Haldex generation 4 type: an
    # electric pump keeps the pressure ready, a valve sets the clamp from the axles' slip speed), so
    # no torque below the slip band and a clamp that follows the slip within the valve's lag
    preload: float = 0.0  # N*m (plate spring); 0: no torque without slip (torque on demand)
    gain: float = 100.0  # N*m per (rad/s)^exponent of slip speed beyond the threshold
    lag: float = 0.08  # s, pressure build-up time constant
    exponent: float = 1.0  # 1: the valve's clamp ~ slip; 2: a speed-sensing pump through a throttle
    threshold: float = 0.5  # rad/s of slip speed the law lets pass without torque (the ECU's slip band)
    active_share: float = 0.3  # active: share of the front axle's torque pre-loaded at pull-away
    active_fade_speed: float = 5.0  # m/s, active: the pre-load fades out linearly up to this speed
    active_yaw_gain: float = 300.0  # N*m per rad/s of yaw rate missing against v kappa (understeer)
    stiffness: float = 3000.0  # N*m/rad, torsional stiffness at the coupling (rear half shafts, propshaft)
    damping: float = 20.0  # N*m*s/rad, in parallel with the stiffness

    def __post_init__(self) -> None:
        if self.mode not in COUPLING_MODES:
            raise ValueError(f"coupling mode must be one of {COUPLING_MODES}, got {self.mode!r}")
        if self.lag <= 0:
            raise ValueError("coupling lag must be > 0")
        if self.stiffness <= 0 or self.damping <= 0:
            raise ValueError("coupling stiffness and damping must be > 0")

    @property
    def code(self) -> float:
        return MODE_CODES[self.mode]

    def law(self, dw):
        """The steady capacity at slip speed dw [rad/s]: 0 off, the capacity locked, C_law on demand."""
        dw = np.asarray(dw, dtype=float)
        if self.mode in (ON_DEMAND, ACTIVE):  # active: the slip law (its command comes on top in the car)
            return coupling_law(dw, self.capacity, self.preload, self.gain, self.exponent, self.threshold)
        return np.full_like(dw, self.capacity if self.mode == LOCKED else 0.0)

    def steady_torque(self, dw):
        """Torque against slip speed when slipping steadily (the coupling map): sgn(dw) C_law(dw)."""
        return np.sign(dw) * self.law(dw)


# The coupling's equations, written once: the vehicle model calls them on arrays (outputs, tests),
# its compiled right-hand side on floats (the solver).

@njit_cached
def coupling_law(dw, capacity, preload, gain, exponent, threshold):
    """C_law = min(capacity, preload + gain e^exponent), e = max(|dw| - threshold, 0) the slip speed
    beyond the threshold; |dw| and the max smoothed over 1e-3 rad/s (a kink would be a corner of
    the right-hand side at every sign change of the slip)."""
    excess = np.sqrt(dw * dw + 1e-6) - threshold
    excess = 0.5 * (excess + np.sqrt(excess * excess + 1e-6))
    return np.minimum(capacity, preload + gain * excess ** exponent)


@njit_cached
def coupling_capacity(mode, state, dw, capacity, preload, gain, exponent, threshold, lag, command):
    """(C, dC/dt) for the mode's code, the lagged capacity state, the slip speed dw and (active) the
    controller's command (:func:`active_command`)."""
    zero = 0.0 * dw
    if mode == OFF_CODE:
        return zero, zero
    if mode == LOCKED_CODE:
        return zero + capacity, zero
    law = coupling_law(dw, capacity, preload, gain, exponent, threshold)
    if mode == ACTIVE_CODE:
        law = np.minimum(capacity, law + command)
    return np.maximum(state, 0.0) + zero, (law - state) / lag


@njit_cached
def active_command(carrier_torque, speed, yaw_rate, curvature, ratio, share, fade_speed, yaw_gain):
    """The active coupling's command [N*m at the coupling]: share x the front axle's drive torque at
    the propshaft while pulling away (fading out linearly by fade_speed), plus yaw_gain x the yaw
    rate the car lacks against speed x route curvature when it understeers."""
    fade = np.maximum(1.0 - np.abs(speed) / fade_speed, 0.0)
    throttle = share * fade * np.maximum(carrier_torque, 0.0) / ratio
    missing = np.maximum(np.abs(speed * curvature) - np.abs(yaw_rate), 0.0)
    return throttle + yaw_gain * missing


@njit_cached
def coupling_element(theta, dw, capacity, stiffness, damping):
    """(T, d theta/dt, loss) of the friction element in series with the shafts' compliance (class
    text): the loss T v_s + d_t (d theta/dt)^2 is >= 0 term by term."""
    trial = stiffness * theta + damping * dw
    torque = np.minimum(np.maximum(trial, -capacity), capacity)
    slip = (trial - torque) / damping
    twist_rate = dw - slip
    return torque, twist_rate, torque * slip + damping * twist_rate * twist_rate


@dataclass(frozen=True)
class Driveline:
    engine: Engine = field(default_factory=Engine)
    gearbox: Gearbox = field(default_factory=Gearbox)
    front: OpenDifferential = field(default_factory=lambda: OpenDifferential(3.94, 0.97))
    rear: OpenDifferential = field(default_factory=lambda: OpenDifferential(2.6, 0.96))
    coupling: Coupling = field(default_factory=Coupling)
